"""Observation features for function-approximating learners: one-hot, grid coordinates, stack
order, flattened poses. Each map turns a batch of raw observations into ``[B, F]`` floats."""

from __future__ import annotations

import torch

from rfrl.envs import block_rules

__all__ = ["FEATURES", "FeatureMap", "GridCoordinates", "OneHot", "Poses", "StackOrder", "make_features"]


class FeatureMap:
    """A map from raw observations ``[B, ...]`` to float features ``[B, size]``.

    ``num_states`` is the number of integer states for tabular observations (then
    :meth:`table` gives the features of every state), ``None`` for continuous ones.
    """

    size: int
    num_states: int | None = None

    def __call__(self, observation: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def table(self) -> torch.Tensor:
        """``[S, size]`` the features of states ``0..S-1`` (tabular observations only)."""
        if self.num_states is None:
            raise ValueError(f"{type(self).__name__} features continuous observations: they have no state table")
        return self(torch.arange(self.num_states))

    def _states(self, observation: torch.Tensor) -> torch.Tensor:
        if observation.dtype.is_floating_point or observation.dtype == torch.bool:
            raise TypeError(f"{type(self).__name__} needs integer states, got {observation.dtype}")
        assert self.num_states is not None
        if observation.numel() and (int(observation.min()) < 0 or int(observation.max()) >= self.num_states):
            raise ValueError(
                f"{type(self).__name__}: states must lie in 0..{self.num_states - 1}, got "
                f"{int(observation.min())}..{int(observation.max())}"
            )
        return observation.reshape(-1)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(size={self.size})"


class OneHot(FeatureMap):
    """Integer state ``s`` -> the ``s``-th unit vector of length ``num_states``.

    Example:
        >>> OneHot(3)(torch.tensor([2, 0])).tolist()
        [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]
    """

    def __init__(self, num_states: int) -> None:
        if num_states < 1:
            raise ValueError(f"OneHot needs num_states >= 1, got {num_states}")
        self.num_states = self.size = int(num_states)

    def __call__(self, observation: torch.Tensor) -> torch.Tensor:
        return torch.nn.functional.one_hot(self._states(observation), self.size).to(torch.float32)


class GridCoordinates(FeatureMap):
    """Cell ``row * width + col`` -> ``(row, col)`` scaled to ``[0, 1]`` (a maze's position).

    Example:
        >>> GridCoordinates(3, 5)(torch.tensor([0, 7, 14])).tolist()
        [[0.0, 0.0], [0.5, 0.5], [1.0, 1.0]]
    """

    size = 2

    def __init__(self, height: int, width: int) -> None:
        if height < 1 or width < 1:
            raise ValueError(f"GridCoordinates needs a positive height and width, got {height}x{width}")
        self.height, self.width = int(height), int(width)
        self.num_states = self.height * self.width

    def __call__(self, observation: torch.Tensor) -> torch.Tensor:
        s = self._states(observation)
        row = torch.div(s, self.width, rounding_mode="floor").to(torch.float32)
        col = torch.remainder(s, self.width).to(torch.float32)
        return torch.stack([row / max(self.height - 1, 1), col / max(self.width - 1, 1)], -1)


class StackOrder(FeatureMap):
    """Block-stacking state -> which block sits at each height: ``[4 heights x 4 blocks]``
    one-hot rows, all zeros above the top of the stack (16 features).

    Example:
        >>> f = StackOrder()(torch.tensor([block_rules.state_index("AC")]))
        >>> f.view(4, 4).argmax(-1).tolist(), f.view(4, 4).sum(-1).tolist()
        ([0, 2, 0, 0], [1.0, 1.0, 0.0, 0.0])
    """

    def __init__(self) -> None:
        n = block_rules.NUM_ACTIONS
        self.num_states = block_rules.NUM_STATES
        self.size = n * n
        table = torch.zeros(self.num_states, n, n)
        for s, stack in enumerate(block_rules.STACKS):
            for height, block in enumerate(stack):
                table[s, height, block] = 1.0
        self._table = table.view(self.num_states, -1)

    def __call__(self, observation: torch.Tensor) -> torch.Tensor:
        return self._table.index_select(0, self._states(observation))


class Poses(FeatureMap):
    """Continuous poses ``[B, *shape]`` (e.g. the JACO env's ``block_poses [B, 4, 7]``) ->
    flattened ``[B, prod(shape)]`` floats.

    Example:
        >>> Poses((2, 3))(torch.ones(5, 2, 3)).shape
        torch.Size([5, 6])
    """

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.shape = tuple(int(s) for s in shape)
        if not self.shape or any(s < 1 for s in self.shape):
            raise ValueError(f"Poses needs a non-empty positive shape, got {shape}")
        self.size = int(torch.Size(self.shape).numel())

    def __call__(self, observation: torch.Tensor) -> torch.Tensor:
        if tuple(observation.shape[1:]) != self.shape:
            raise ValueError(f"Poses expects [B, {', '.join(map(str, self.shape))}] observations, got {tuple(observation.shape)}")
        return observation.reshape(observation.shape[0], -1).to(torch.float32)


#: Feature names that :func:`make_features` knows.
FEATURES: tuple[str, ...] = ("one-hot", "row-col", "stack-order", "poses")


def make_features(name: str, env: object, *, observation_key: str = "observation") -> FeatureMap:
    """The feature map ``name`` (one of :data:`FEATURES`) for a base env.

    ``one-hot`` needs ``env.num_states``; ``row-col`` a maze (``env.layout``); ``stack-order``
    the block-stacking state numbering; ``poses`` reads the shape of ``observation_key`` in
    the env's observation spec.
    """
    if name == "one-hot":
        n = getattr(env, "num_states", None)
        if n is None:
            raise ValueError(f"one-hot features need an env with num_states; {type(env).__name__} has none")
        return OneHot(int(n))
    if name == "row-col":
        layout = getattr(env, "layout", None)
        if layout is None:
            raise ValueError(f"row-col features need a grid maze; {type(env).__name__} has no layout")
        return GridCoordinates(layout.height, layout.width)
    if name == "stack-order":
        n = getattr(env, "num_states", None)
        if n != block_rules.NUM_STATES:
            raise ValueError(f"stack-order features need the block-stacking states (65), got {type(env).__name__} with {n}")
        return StackOrder()
    if name == "poses":
        spec = env.observation_spec[observation_key]  # type: ignore[attr-defined]
        return Poses(tuple(spec.shape[1:]))
    raise ValueError(f"unknown features {name!r}: choose from {', '.join(FEATURES)}")
