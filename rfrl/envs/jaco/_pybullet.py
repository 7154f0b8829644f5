"""PyBullet, imported once with a clear message when the ``sim`` extra is missing."""

from __future__ import annotations

try:
    import pybullet
except ImportError as err:  # pragma: no cover - exercised in a subprocess test
    raise ImportError(
        "the JACO block-stacking env needs PyBullet, which is not installed: "
        "pip install rfrl[sim]"
    ) from err

__all__ = ["pybullet"]
