"""Observation features: writes a learner's float input next to the raw observation."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform

from rfrl.transforms.feature_maps import FeatureMap

__all__ = ["ObservationFeatures"]


class ObservationFeatures(Transform):
    """Adds ``features = feature_map(observation)`` to every step and reset output.

    The raw observation stays as it is (the :class:`~rfrl.DangerSet`, recovery and the
    convergence check key on it); a function-approximating learner reads ``features``. Put
    the transform **last** in the stack, after :class:`~rfrl.transforms.MultiStateRecovery`
    has rewritten a recovered step's observation, so the features are those of the state the
    robot is actually in.

    Args:
        feature_map: a :class:`~rfrl.transforms.feature_maps.FeatureMap` (one-hot, grid
            coordinates, stack order, poses, ...).

    Keyword Args:
        in_key: the raw observation. Default ``"observation"``.
        out_key: where the ``[B, F]`` float features go. Default ``"features"``.

    Example:
        >>> from torchrl.envs import TransformedEnv
        >>> from rfrl.envs import MazeEnv
        >>> from rfrl.transforms.feature_maps import GridCoordinates
        >>> env = TransformedEnv(MazeEnv("maze-4x4"), ObservationFeatures(GridCoordinates(4, 4)))
        >>> td = env.reset()
        >>> td["action"] = torch.tensor([1])  # south
        >>> env.step(td)["next", "features"].tolist()
        [[0.3333333432674408, 0.0]]
    """

    def __init__(self, feature_map: FeatureMap, *, in_key: NestedKey = "observation", out_key: NestedKey = "features") -> None:
        if not isinstance(feature_map, FeatureMap):
            raise TypeError(f"feature_map must be a FeatureMap, got {type(feature_map).__name__}")
        super().__init__(in_keys=[in_key], out_keys=[out_key])
        self.feature_map = feature_map
        self.in_key, self.out_key = in_key, out_key

    def _write(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set(self.out_key, self.feature_map(tensordict.get(self.in_key)))
        return tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        return self._write(next_tensordict)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._write(tensordict_reset)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Without an env: features of ``in_key`` (and of ``("next", in_key)`` if present)."""
        if ("next", self.in_key) in tensordict.keys(True):
            self._write(tensordict.get("next"))
        return self._write(tensordict)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        if self.in_key not in observation_spec.keys(True):
            raise KeyError(
                f"ObservationFeatures needs {self.in_key!r} in the observation spec; found "
                f"{sorted(map(str, observation_spec.keys(True, True)))}"
            )
        observation_spec[self.out_key] = Unbounded(
            shape=(*observation_spec.shape, self.feature_map.size), dtype=torch.float32
        )
        return observation_spec

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.feature_map!r}, {self.in_key!r} -> {self.out_key!r})"
