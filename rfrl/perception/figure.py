"""The query set of the known mazes (the paper's Fig. 8): the 10 objects' four views, with predicted labels."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rfrl.perception.dataset import render_instances
from rfrl.perception.known_maze import MAZE_OBJECTS
from rfrl.perception.predictor import RelationPredictor
from rfrl.perception.render import Scene
from rfrl.perception.shapes import TEST_CATEGORIES

__all__ = ["plot_queries", "query_views"]


def query_views(image_size: int) -> np.ndarray:
    """``[10, 4, H, W, 3]``: the four views (N, S, E, W) of each query-set object."""
    with Scene(image_size) as scene:
        return np.concatenate([render_instances(scene, "test", c, [i]) for c, i in MAZE_OBJECTS])


def plot_queries(predictor: RelationPredictor, out: str | Path) -> dict[str, float]:
    """Draws the query set with each view's predicted label (green right, red wrong) to ``out``;
    returns the share of views classified right and of views detected as obstacles."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    views = query_views(predictor.image_size)
    labels, best = predictor.classify(views.reshape(-1, *views.shape[2:]))
    labels, best = labels.reshape(len(views), 4), best.reshape(len(views), 4)
    names = list(TEST_CATEGORIES)
    fig, axes = plt.subplots(len(views) // 2, 8, figsize=(12, 8.4))
    for o, (c, i) in enumerate(MAZE_OBJECTS):
        for d in range(4):
            ax = axes[o // 2, (o % 2) * 4 + d]
            ax.imshow(views[o, d], interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            guess = "none" if labels[o, d] < 0 else names[int(labels[o, d])]
            ax.set_title(f"{guess} {best[o, d]:.2f}", fontsize=8, color="green" if int(labels[o, d]) == c else "red")
            if d == 0:
                ax.set_ylabel(f"{names[c]} #{i}", fontsize=8)
    fig.suptitle("Query set of the known mazes: 10 objects seen N, S, E, W; predicted class and max relation score", fontsize=10)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    truth = np.array([c for c, _ in MAZE_OBJECTS])[:, None]
    return {"accuracy": float((labels.numpy() == truth).mean()), "detected": float((labels.numpy() >= 0).mean())}
