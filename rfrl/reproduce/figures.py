"""The reproduction's figures: learning curves, the N x step-limit grid (Figures 6-7) and
Table 7's resets against N and the step limit."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rfrl.training.loop import CURVE_FIELDS

__all__ = ["grid_figure", "learning_curves", "table7_figure"]

_COLOURS = {"standard": "#7f7f7f", "fp": "#1f77b4", "msr": "#ff7f0e", "rfrl": "#2ca02c", "reset-policy": "#9467bd"}


def _save(fig: Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    return path


def learning_curves(curves: Mapping[str, np.ndarray], path: Path, *, title: str) -> Path:
    """Cumulative manual resets and failures against total steps, one line a method.

    Args:
        curves: ``{method: [seeds, episodes, fields]}`` (fields as :data:`CURVE_FIELDS`).
        path: the PNG to write.
        title: the figure's title.
    """
    steps_i = CURVE_FIELDS.index("total_steps")
    fig = Figure(figsize=(10, 4))
    axes = fig.subplots(1, 2)
    for name, data in curves.items():
        mean = data.astype(np.float64).mean(0)  # [episodes, fields]
        x = mean[:, steps_i]
        for ax, field in zip(axes, ("resets", "failures")):
            ax.plot(x, mean[:, CURVE_FIELDS.index(field)], label=name, color=_COLOURS.get(name), lw=1.8)
    for ax, field in zip(axes, ("manual resets", "failures")):
        ax.set_xlabel("total steps (mean over seeds)")
        ax.set_ylabel(f"cumulative {field}")
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle(title)
    return _save(fig, path)


def grid_figure(
    means: Mapping[tuple[int, int], float],
    path: Path,
    *,
    x_values: Sequence[int],
    line_values: Sequence[int],
    x_is_n: bool,
    title: str,
) -> Path:
    """Mean manual resets over the (N, step limit) grid: one line per value of the other axis.

    Args:
        means: ``{(N, max_steps): mean resets}``.
        x_values: the values on the x axis (N for Figure 6, step limits for Figure 7).
        line_values: the values drawn as separate lines.
        x_is_n: whether the x axis is N.
    """
    fig = Figure(figsize=(6.5, 4.2))
    ax = fig.subplots()
    cmap = __import__("matplotlib").colormaps["viridis"]
    for i, line in enumerate(line_values):
        ys = [means[(x, line) if x_is_n else (line, x)] for x in x_values]
        colour = cmap(i / max(len(line_values) - 1, 1))
        label = f"{line} steps" if x_is_n else f"N = {line}"
        ax.plot(list(x_values), ys, marker="o", ms=3, color=colour, label=label)
    ax.set_xlabel("recovery limit N" if x_is_n else "maximum steps per episode")
    ax.set_ylabel("manual resets (mean over 50 runs)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title)
    return _save(fig, path)


def table7_figure(
    means: Mapping[str, Mapping[tuple[int, int], tuple[float, float]]],
    paper: Mapping[tuple[int, int], float],
    path: Path,
    *,
    n_values: Sequence[int],
    step_values: Sequence[int],
    steps_at: int,
    n_at: int,
    title: str,
) -> Path:
    """Manual resets against N (at ``steps_at`` steps) and against the step limit (at
    ``n_at``): one colour a method, solid over the budget, dashed up to convergence, the
    paper's values as black crosses.

    Args:
        means: ``{method: {(N, max_steps): (resets to converge, resets over the budget)}}``.
        paper: ``{(N, max_steps): the paper's resets}``.
        path: the PNG to write.
    """
    fig = Figure(figsize=(10, 4))
    axes = fig.subplots(1, 2, sharey=True)
    panels = (
        (axes[0], list(n_values), [(n, steps_at) for n in n_values], f"recovery limit N ({steps_at} steps an episode)"),
        (axes[1], list(step_values), [(n_at, s) for s in step_values], f"maximum steps per episode (N = {n_at})"),
    )
    for ax, xs, keys, label in panels:
        for method, table in means.items():
            colour = _COLOURS.get(method)
            ax.plot(xs, [table[k][1] for k in keys], marker="o", color=colour, label=f"{method}, over the budget")
            ax.plot(xs, [table[k][0] for k in keys], marker=".", ls="--", color=colour, label=f"{method}, to converge")
        known = [(x, paper[k]) for x, k in zip(xs, keys) if k in paper]
        if known:
            ax.plot(*zip(*known), "kx", ms=8, mew=2, ls="none", label="paper (MSR)")
        ax.set_xlabel(label)
        ax.set_xticks(xs)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("manual resets (mean over runs)")
    axes[1].legend(fontsize=7)
    fig.suptitle(title)
    return _save(fig, path)
