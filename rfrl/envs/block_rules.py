"""The block-stacking task's rules (paper section 4.3, Tables 6-7), shared by every block env.

Four blocks, A (purple), B (green), C (orange) and D (blue), are stacked one at a time at a
target. The state is the order of the blocks at the target, bottom first; an action places one
unplaced block on top. A stack falls when it breaks a rule:

- A must be at the bottom;
- D must be above C;
- D must be above B, but not directly on B.

So A-B-C-D is the only full stack that stands (the goal); A-C-D, A-D, A-B-D, A-C-B-D and
anything that does not start with A fall. A-C-B stands but is a dead end: its one remaining
action (D) always fails.

States are numbered once for all envs (:data:`STACKS`): every ordered stack of distinct blocks
of length 0 to 4, shortest first, then in lexicographic order of block indices, so state 0 is
the empty target and the numbering never depends on which stacks are reachable.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import permutations

__all__ = [
    "BLOCKS",
    "COLORS",
    "GOAL",
    "NUM_ACTIONS",
    "NUM_STATES",
    "STACKS",
    "block_index",
    "falls",
    "is_goal",
    "stack_name",
    "state_index",
]

#: Block names; the action ``i`` places ``BLOCKS[i]``.
BLOCKS: tuple[str, ...] = ("A", "B", "C", "D")
#: Block colours (RGBA), as in the paper's photographs.
COLORS: dict[str, tuple[float, float, float, float]] = {
    "A": (0.50, 0.20, 0.70, 1.0),  # purple
    "B": (0.15, 0.65, 0.25, 1.0),  # green
    "C": (0.95, 0.55, 0.10, 1.0),  # orange
    "D": (0.15, 0.35, 0.85, 1.0),  # blue
}
NUM_ACTIONS = len(BLOCKS)
#: Every stack (bottom first, block indices), indexed by state number.
STACKS: tuple[tuple[int, ...], ...] = tuple(
    stack for length in range(NUM_ACTIONS + 1) for stack in permutations(range(NUM_ACTIONS), length)
)
NUM_STATES = len(STACKS)  # 1 + 4 + 12 + 24 + 24 = 65
_INDEX = {stack: i for i, stack in enumerate(STACKS)}
_A, _B, _C, _D = range(NUM_ACTIONS)
#: The goal stack A-B-C-D as block indices.
GOAL: tuple[int, ...] = (_A, _B, _C, _D)


def block_index(name: str | int) -> int:
    """The index of a block given by name (``"A"``..``"D"``, any case) or index."""
    if isinstance(name, bool):
        raise TypeError(f"a block is a name A-D or an index 0-3, got {name!r}")
    if isinstance(name, int):
        if not 0 <= name < NUM_ACTIONS:
            raise ValueError(f"block index must lie in 0..{NUM_ACTIONS - 1}, got {name}")
        return name
    key = str(name).strip().upper()
    if key not in BLOCKS:
        raise ValueError(f"unknown block {name!r}; the blocks are {', '.join(BLOCKS)}")
    return BLOCKS.index(key)


def _indices(stack: Sequence[str | int]) -> tuple[int, ...]:
    out = tuple(block_index(b) for b in stack)
    if len(set(out)) != len(out):
        raise ValueError(f"a block appears twice in the stack {stack_name(out)}")
    return out


def falls(stack: Sequence[str | int]) -> bool:
    """Whether a stack (bottom first, names or indices) breaks a rule and falls over.

    Example:
        >>> falls("ABC"), falls("ACD"), falls("ACBD"), falls("B"), falls("ABCD")
        (False, True, True, True, False)
    """
    s = _indices(stack)
    if s and s[0] != _A:
        return True
    if _D in s:
        d = s.index(_D)
        below = s[:d]
        if _C not in below or _B not in below or s[d - 1] == _B:
            return True
    return False


def is_goal(stack: Sequence[str | int]) -> bool:
    """Whether the stack is the goal A-B-C-D."""
    return _indices(stack) == GOAL


def state_index(stack: Sequence[str | int]) -> int:
    """The state number of a stack (see :data:`STACKS`).

    Example:
        >>> state_index(""), state_index("A"), state_index("ABCD") == NUM_STATES - 24
        (0, 1, True)
    """
    return _INDEX[_indices(stack)]


def stack_name(stack: Sequence[int] | int) -> str:
    """A stack (block indices, or a state number) as letters, bottom first; ``"-"`` if empty."""
    if isinstance(stack, int):
        if not 0 <= stack < NUM_STATES:
            raise ValueError(f"state must lie in 0..{NUM_STATES - 1}, got {stack}")
        stack = STACKS[stack]
    return "".join(BLOCKS[i] for i in stack) or "-"
