"""A sparse A_d(s) keyed on observations: memory grows with the failures, not the state space."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
import torch
from torch import nn

__all__ = ["KeyedDangerSet"]

_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_S30, _S27, _S31 = np.uint64(30), np.uint64(27), np.uint64(31)


@numba.njit(cache=True)
def _hash_cells(cells, out):  # pragma: no cover - compiled
    """SplitMix64-chained hash of every row of integer grid cells, as int64."""
    for b in range(cells.shape[0]):
        h = np.uint64(0x243F6A8885A308D3)
        for f in range(cells.shape[1]):
            z = (h ^ np.uint64(cells[b, f])) * _GOLDEN
            z = (z ^ (z >> _S30)) * _MIX1
            z = (z ^ (z >> _S27)) * _MIX2
            h = z ^ (z >> _S31)
        out[b] = np.int64(h)


@numba.njit(cache=True, inline="always")
def _find(runs, keys, b, key):  # pragma: no cover - compiled
    """Index of ``(b, key)`` in the lexicographically sorted ``(runs, keys)``, or -1."""
    lo, hi = 0, runs.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if runs[mid] < b or (runs[mid] == b and keys[mid] < key):
            lo = mid + 1
        else:
            hi = mid
    if lo < runs.shape[0] and runs[lo] == b and keys[lo] == key:
        return lo
    return -1


@numba.njit(cache=True)
def _lookup(runs, keys, unsafe, queries, out):  # pragma: no cover - compiled
    """``out[b, n, :]`` = the recorded row of ``(b, queries[b, n])`` (all False if none)."""
    for b in range(queries.shape[0]):
        for n in range(queries.shape[1]):
            i = _find(runs, keys, b, queries[b, n])
            for a in range(out.shape[2]):
                out[b, n, a] = unsafe[i, a] if i >= 0 else False


@numba.njit(cache=True)
def _set(runs, keys, unsafe, queries, rows, where, out_missing):  # pragma: no cover - compiled
    """ORs ``rows[b]`` into the entry of ``(b, queries[b])`` where set; flags missing entries."""
    for b in range(queries.shape[0]):
        out_missing[b] = False
        if not where[b]:
            continue
        i = _find(runs, keys, b, queries[b])
        if i < 0:
            out_missing[b] = True
            continue
        for a in range(rows.shape[1]):
            unsafe[i, a] = unsafe[i, a] or rows[b, a]


class KeyedDangerSet(nn.Module):
    """``A_d(s)`` stored sparsely: one row of ``A`` booleans per ``(run, state key)`` that has
    a recorded (or predicted) dangerous action, and nothing for every other state.

    The paper notes that the matrix of unsafe state-action pairs "is usually highly sparse" and
    can be compressed; this set holds only the rows with at least one dangerous action, as
    arrays sorted by ``(run, key)`` (binary search on lookup), so its memory is
    ``O(rows with a failure)``, whatever the size of the state space. It has the interface of
    :class:`~rfrl.DangerSet` (``lookup``, ``record``, ``add``, ``count``, ``clear``) and works
    with :class:`~rfrl.transforms.FailurePrevention` and
    :class:`~rfrl.transforms.MultiStateRecovery` the same way.

    **Keys** (:meth:`key_of`): an integer observation ``[B]`` is its own key (exact). A
    floating-point observation ``[B, ...]`` (e.g. block poses) is discretised on a grid of
    side ``resolution`` whose cells are centred on the multiples of the side:
    ``cell = round(x / resolution)`` per coordinate, and the key is a 64-bit hash of the cell
    (SplitMix64 chained over the coordinates). Two observations share their ``A_d`` exactly
    when they fall into the same grid cell (up to a 64-bit hash collision, probability
    ~ rows² / 2⁶⁴). Centred cells keep a coordinate that is nominally 0 in one cell: a
    quaternion's ``x = ±1e-6`` of simulator noise would straddle the cell border at 0 of a
    ``floor`` grid, and the same stack would get two keys. Choose the resolution below the
    distance at which two states should count as different (for poses: a fraction of a
    block's size).

    With ``num_states`` set (integer keys ``0..S-1``), :attr:`unsafe` gives the dense
    ``[B, S, A]`` view the convergence check and the results read; it is rebuilt only when
    the set changed. Continuous keys get the same view from :meth:`bind_states`: the
    observation each of ``S`` symbolic states shows (the JACO env's poses of every stack), so
    that row ``s`` of the view is ``A_d`` at that observation's key.

    Keyword Args:
        batch_size: number of runs ``B``.
        num_actions: number of actions ``A``.
        resolution: grid side for continuous observations (``None``: integer keys only).
        num_states: optional number of integer states, for the dense view.

    Example:
        >>> ds = KeyedDangerSet(batch_size=2, num_actions=3)
        >>> keys = ds.key_of(torch.tensor([10**12, 7]))  # integer keys: any range
        >>> ds.record(keys, torch.tensor([2, 0]), torch.tensor([True, False]))
        >>> ds.lookup(keys).tolist(), ds.count().tolist(), ds.num_rows
        ([[False, False, True], [False, False, False]], [1, 0], 1)
        >>> poses = KeyedDangerSet(batch_size=1, num_actions=2, resolution=0.05)
        >>> bool(poses.key_of(torch.tensor([[0.51, 1e-6]])) == poses.key_of(torch.tensor([[0.52, -1e-6]])))
        True
    """

    def __init__(
        self,
        *,
        batch_size: int,
        num_actions: int,
        resolution: float | None = None,
        num_states: int | None = None,
    ) -> None:
        super().__init__()
        for name, value in (("batch_size", batch_size), ("num_actions", num_actions)):
            if int(value) < 1:
                raise ValueError(f"KeyedDangerSet {name} must be >= 1, got {value}")
        if resolution is not None and not resolution > 0:
            raise ValueError(f"resolution must be > 0, got {resolution}")
        if num_states is not None and int(num_states) < 1:
            raise ValueError(f"num_states must be >= 1, got {num_states}")
        self.batch_size, self.num_actions = int(batch_size), int(num_actions)
        self.resolution = resolution
        self.num_states = None if num_states is None else int(num_states)
        self._runs = np.zeros(0, np.int64)
        self._keys = np.zeros(0, np.int64)
        self._unsafe = np.zeros((0, self.num_actions), np.bool_)
        self._version = 0
        self._dense_version = -1
        self._dense: torch.Tensor | None = None
        self._state_keys: torch.Tensor | None = None  # [S] keys of the symbolic states (bind_states)

    # -- keys ---------------------------------------------------------------------------
    def key_of(self, observation: torch.Tensor) -> torch.Tensor:
        """``[B]`` int64 keys of a batch of observations (see the class docstring)."""
        if observation.shape[:1] != (self.batch_size,):
            raise ValueError(f"KeyedDangerSet expects observations [{self.batch_size}, ...], got {tuple(observation.shape)}")
        return self._keys_of_rows(observation)

    def _keys_of_rows(self, observation: torch.Tensor) -> torch.Tensor:
        n = observation.shape[0]
        if not observation.dtype.is_floating_point:
            if observation.dim() == 1:
                return observation.to(torch.int64)
            cells = observation.reshape(n, -1).to(torch.int64)
        else:
            if self.resolution is None:
                raise ValueError("continuous observations need a KeyedDangerSet resolution (the grid side)")
            cells = torch.round(observation.reshape(n, -1).double() / self.resolution).to(torch.int64)
        out = np.empty(n, np.int64)
        _hash_cells(cells.contiguous().numpy(), out)
        return torch.from_numpy(out)

    def bind_states(self, observations: torch.Tensor) -> None:
        """Gives the dense view ``S`` rows for continuous keys: ``observations[s]`` (``[S, ...]``)
        is what the env shows in symbolic state ``s``, and row ``s`` of :attr:`unsafe` is
        ``A_d`` at its key. Sets :attr:`num_states` to ``S``."""
        if observations.dim() < 1 or observations.shape[0] < 1:
            raise ValueError(f"bind_states needs [S, ...] observations with S >= 1, got {tuple(observations.shape)}")
        self._state_keys = self._keys_of_rows(observations)
        self.num_states = int(observations.shape[0])
        self._dense_version = -1

    # -- the set ------------------------------------------------------------------------
    def lookup(self, keys: torch.Tensor) -> torch.Tensor:
        """``A_d`` of each run's key: ``[B] -> [B, A]`` (or ``[B, N] -> [B, N, A]``)."""
        q = keys.reshape(self.batch_size, -1).to(torch.int64).contiguous().numpy()
        out = np.empty((*q.shape, self.num_actions), np.bool_)
        _lookup(self._runs, self._keys, self._unsafe, q, out)
        return torch.from_numpy(out).view(*keys.shape, self.num_actions)

    def _or_rows(self, keys: torch.Tensor, rows: np.ndarray, where: np.ndarray) -> None:
        q = keys.reshape(-1).to(torch.int64).contiguous().numpy()
        missing = np.empty(self.batch_size, np.bool_)
        _set(self._runs, self._keys, self._unsafe, q, rows, where, missing)
        if missing.any():
            new_runs = np.nonzero(missing)[0].astype(np.int64)
            runs = np.concatenate([self._runs, new_runs])
            keys_all = np.concatenate([self._keys, q[new_runs]])
            unsafe = np.concatenate([self._unsafe, rows[new_runs]])
            order = np.lexsort((keys_all, runs))
            self._runs, self._keys, self._unsafe = runs[order], keys_all[order], unsafe[order]
        self._version += 1

    def record(self, keys: torch.Tensor, actions: torch.Tensor, where: torch.Tensor) -> None:
        """Adds ``(keys[b], actions[b])`` to run ``b``'s set for the rows where ``where`` is set."""
        w = where.reshape(-1).numpy()
        if not w.any():
            return
        a = actions.reshape(-1).to(torch.int64).numpy()
        if ((a < 0) | (a >= self.num_actions))[w].any():
            raise ValueError(f"KeyedDangerSet.record: actions must lie in 0..{self.num_actions - 1}")
        rows = np.zeros((self.batch_size, self.num_actions), np.bool_)
        rows[np.nonzero(w)[0], a[w]] = True
        self._or_rows(keys, rows, w)

    def add(self, keys: torch.Tensor, unsafe_BA: torch.Tensor) -> None:
        """Adds whole rows of predicted unsafe actions: ``unsafe_BA[b]`` at ``keys[b]``."""
        rows = unsafe_BA.numpy()
        where = rows.any(-1)
        if where.any():
            self._or_rows(keys, rows.copy(), where)

    def count(self) -> torch.Tensor:
        """``[B]`` number of recorded state-action pairs per run."""
        counts = np.zeros(self.batch_size, np.int64)
        np.add.at(counts, self._runs, self._unsafe.sum(-1))
        return torch.from_numpy(counts)

    @property
    def num_rows(self) -> int:
        """Stored ``(run, key)`` rows: the memory is ``num_rows * (16 + A)`` bytes."""
        return int(self._runs.shape[0])

    def clear(self) -> None:
        """Forgets every recorded pair."""
        self._runs, self._keys = np.zeros(0, np.int64), np.zeros(0, np.int64)
        self._unsafe = np.zeros((0, self.num_actions), np.bool_)
        self._version += 1

    # -- the dense view -------------------------------------------------------------------
    @property
    def unsafe(self) -> torch.Tensor:
        """``[B, S, A]`` dense view (integer keys ``0..S-1`` and ``num_states``, or the states
        of :meth:`bind_states`)."""
        if self.num_states is None:
            raise ValueError("the dense view needs num_states (integer keys 0..S-1)")
        if self._dense_version != self._version or self._dense is None:
            if self._state_keys is not None:
                view = self.lookup(self._state_keys.unsqueeze(0).expand(self.batch_size, -1))
                self._dense, self._dense_version = view, self._version
                return view
            dense = np.zeros((self.batch_size, self.num_states, self.num_actions), np.bool_)
            inside = (self._keys >= 0) & (self._keys < self.num_states)
            if not inside.all():
                raise ValueError(f"keys outside 0..{self.num_states - 1} have no place in the dense view")
            dense[self._runs, self._keys] = self._unsafe
            self._dense, self._dense_version = torch.from_numpy(dense), self._version
        return self._dense

    @property
    def unsafe_np(self) -> np.ndarray:
        """The dense view as a numpy array (for the compiled convergence check)."""
        return self.unsafe.numpy()

    # -- checkpoints ----------------------------------------------------------------------
    def get_extra_state(self) -> Any:
        return {
            "runs": torch.from_numpy(self._runs.copy()), "keys": torch.from_numpy(self._keys.copy()),
            "unsafe": torch.from_numpy(self._unsafe.copy()),
        }

    def set_extra_state(self, state: Any) -> None:
        unsafe = state["unsafe"].numpy()
        if unsafe.ndim != 2 or unsafe.shape[1] != self.num_actions:
            raise ValueError(f"KeyedDangerSet state has {unsafe.shape} rows, expected [K, {self.num_actions}]")
        self._runs, self._keys = state["runs"].numpy().copy(), state["keys"].numpy().copy()
        self._unsafe = unsafe.copy()
        self._version += 1

    def extra_repr(self) -> str:
        return f"batch_size={self.batch_size}, num_actions={self.num_actions}, rows={self.num_rows}, resolution={self.resolution}"
