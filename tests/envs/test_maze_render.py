"""Tests for rfrl.envs.maze_render: greedy paths, the text view and the PNG view."""

from __future__ import annotations

import itertools
import sys
from collections import deque
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
import torch

from rfrl.envs.maze_layout import ACTION_NAMES, MazeLayout
from rfrl.envs.maze_render import greedy_path, render_png, render_text

N, S, E, W = range(4)

# maze-4x4:   S...   An optimal route: E, E, S, S, S, E
#             .#.#   through cells 0 -> 1 -> 2 -> 6 -> 10 -> 14 -> 15.
#             ...#
#             #..G
ROUTE_ACTIONS = (E, E, S, S, S, E)
ROUTE_CELLS = [0, 1, 2, 6, 10, 14, 15]


@pytest.fixture(scope="module")
def maze4() -> MazeLayout:
    return MazeLayout.from_name("maze-4x4")


def route_q(layout: MazeLayout, cells: list[int], actions: tuple[int, ...]) -> torch.Tensor:
    """A Q table that is 1 for ``actions[i]`` at ``cells[i]`` and 0 everywhere else."""
    q = torch.zeros(layout.num_cells, 4)
    for cell, action in zip(cells, actions):
        q[cell, action] = 1.0
    return q


def distance_q(layout: MazeLayout) -> torch.Tensor:
    """Q = minus the BFS distance to the goal of the cell an action reaches (-1e9 if none)."""
    dist = {layout.goal: 0}
    queue = deque([layout.goal])
    while queue:
        cell = queue.popleft()
        for a in range(4):
            nxt = layout.neighbour(cell, a)
            if nxt is not None and nxt not in dist and not layout.is_obstacle(nxt):
                dist[nxt] = dist[cell] + 1
                queue.append(nxt)
    target, _ = layout.transition_tables()
    q = torch.full((layout.num_cells, 4), -1e9)
    for s in range(layout.num_cells):
        for a in range(4):
            t = int(target[s, a])
            if t != s and t in dist:
                q[s, a] = -float(dist[t])
    return q


# -- greedy_path ------------------------------------------------------------------------
def test_route_is_a_valid_optimal_route(maze4: MazeLayout) -> None:
    cell = maze4.start
    for action, expected in zip(ROUTE_ACTIONS, ROUTE_CELLS[1:]):
        cell = maze4.neighbour(cell, action)
        assert cell == expected and not maze4.is_obstacle(cell)
    assert cell == maze4.goal
    assert len(ROUTE_ACTIONS) == maze4.shortest_path_length == 6


def test_greedy_path_follows_preferred_route(maze4: MazeLayout) -> None:
    q = route_q(maze4, ROUTE_CELLS, ROUTE_ACTIONS)
    path = greedy_path(maze4, q)
    assert path == ROUTE_CELLS
    assert path[0] == maze4.start and path[-1] == maze4.goal


@pytest.mark.parametrize("name", ["maze-4x4", "maze-11x11"])
def test_greedy_path_of_distance_q_is_shortest(name: str) -> None:
    layout = MazeLayout.from_name(name)
    path = greedy_path(layout, distance_q(layout))
    assert path[0] == layout.start and path[-1] == layout.goal
    assert len(path) - 1 == layout.shortest_path_length
    assert len(set(path)) == len(path)
    for a, b in itertools.pairwise(path):
        assert not layout.is_obstacle(b)
        assert b in {layout.neighbour(a, act) for act in range(4)}


def test_greedy_path_stops_before_obstacle(maze4: MazeLayout) -> None:
    # Start goes S to cell 4, then E would enter the obstacle at cell 5 (row 1, col 1).
    q = route_q(maze4, [0, 4], (S, E))
    assert maze4.is_obstacle(5)
    assert greedy_path(maze4, q) == [0, 4]


def test_greedy_path_stops_at_cycle(maze4: MazeLayout) -> None:
    q = route_q(maze4, [0, 1, 2, 6], (E, E, S, N))  # 6 -> N goes back to 2
    assert greedy_path(maze4, q) == [0, 1, 2, 6]
    # Bumping into the outer wall keeps the agent in place: that is a repeat, too.
    assert greedy_path(maze4, route_q(maze4, [0], (N,))) == [0]


def test_ties_go_to_lowest_allowed_action(maze4: MazeLayout) -> None:
    q = torch.zeros(maze4.num_cells, 4)
    assert greedy_path(maze4, q) == [0]  # all tied -> N -> wall -> stays -> stop
    mask = torch.zeros(maze4.num_cells, 4, dtype=torch.bool)
    mask[:, [S, E]] = True  # S and E tie everywhere; S (index 1) wins
    assert greedy_path(maze4, q, action_mask_SA=mask) == [0, 4, 8]  # 12 is an obstacle


def test_mask_overrides_larger_q(maze4: MazeLayout) -> None:
    q = route_q(maze4, ROUTE_CELLS, ROUTE_ACTIONS)
    mask = torch.ones(maze4.num_cells, 4, dtype=torch.bool)
    mask[0, E] = False  # E is the best at the start, but forbidden
    q[0, S] = 0.5
    assert greedy_path(maze4, q, action_mask_SA=mask)[:2] == [0, 4]
    mask[0] = False  # nothing allowed at the start
    assert greedy_path(maze4, q, action_mask_SA=mask) == [0]


def test_max_moves(maze4: MazeLayout) -> None:
    q = route_q(maze4, ROUTE_CELLS, ROUTE_ACTIONS)
    assert greedy_path(maze4, q, max_moves=2) == [0, 1, 2]
    assert greedy_path(maze4, q, max_moves=0) == [0]
    assert greedy_path(maze4, q, max_moves=100) == ROUTE_CELLS


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"q_values_SA": torch.zeros(15, 4)}, r"q_values_SA has shape \(15, 4\).*\[16, 4\]"),
        ({"q_values_SA": torch.zeros(16)}, "q_values_SA has shape"),
        ({"action_mask_SA": torch.ones(16, 3, dtype=torch.bool)}, "action_mask_SA has shape"),
        ({"action_mask_SA": torch.ones(16, 4)}, "action_mask_SA must be a bool tensor"),
        ({"max_moves": -1}, "max_moves must be >= 0"),
        ({"q_values_SA": torch.full((16, 4), float("nan"))}, "NaN"),
    ],
)
def test_greedy_path_rejects_bad_input(maze4: MazeLayout, kwargs: dict, match: str) -> None:
    kwargs = {"q_values_SA": torch.zeros(16, 4), **kwargs}
    with pytest.raises(ValueError, match=match):
        greedy_path(maze4, **kwargs)


# -- render_text ------------------------------------------------------------------------
def test_render_text_plain_is_the_layout(maze4: MazeLayout) -> None:
    assert render_text(maze4) == "S...\n.#.#\n...#\n#..G"


def test_render_text_path_and_danger(maze4: MazeLayout) -> None:
    danger = torch.zeros(16, 4, dtype=torch.bool)
    danger[1, N] = True  # on the path: stays '*'
    danger[4, S] = danger[4, E] = True  # (1, 0): two actions
    danger[8, S] = True  # (2, 0): S enters the obstacle at (3, 0)
    danger[0, W] = True  # on the start: stays 'S'
    text = render_text(maze4, path=ROUTE_CELLS, danger_SA=danger)
    lines = text.split("\n")
    assert lines[:4] == ["S**.", "!#*#", "!.*#", "#.*G"]
    assert lines[4] == (
        "unsafe actions recorded: 5 (cell (0,0): W; cell (0,1): N; cell (1,0): S,E; cell (2,0): S)"
    )
    assert len(lines) == 5
    # Every '#' in the view is an obstacle of the layout and vice versa.
    for r, line in enumerate(lines[:4]):
        for c, ch in enumerate(line):
            assert (ch == "#") == maze4.is_obstacle(r * 4 + c)


def test_render_text_counts_every_action(maze4: MazeLayout) -> None:
    _, blocked = maze4.transition_tables()
    text = render_text(maze4, danger_SA=blocked)
    legend = text.split("\n")[-1]
    assert legend.startswith(f"unsafe actions recorded: {int(blocked.sum())} (")
    assert legend.count("cell (") == int(blocked.any(dim=1).sum())
    assert render_text(maze4, danger_SA=torch.zeros(16, 4, dtype=torch.bool)).endswith(
        "\nunsafe actions recorded: 0"
    )
    assert ACTION_NAMES == ("N", "S", "E", "W")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"danger_SA": torch.zeros(16, 3, dtype=torch.bool)}, r"danger_SA has shape.*\[16, 4\]"),
        ({"danger_SA": torch.zeros(16, 4)}, "danger_SA must be a bool tensor"),
        ({"danger_SA": [[False] * 4] * 16}, "danger_SA must be a torch.Tensor"),
        ({"path": [0, 16]}, r"path\[1\] = 16 is outside.*0\.\.15"),
        ({"path": [0, -1]}, r"path\[1\] = -1 is outside"),
        ({"path": [0, 5]}, r"path\[1\] = 5 \(row 1, col 1\) is an obstacle"),
        ({"path": [0, 1.0]}, "not an int cell id"),
    ],
)
def test_renderers_reject_bad_input(
    maze4: MazeLayout, tmp_path: Path, kwargs: dict, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        render_text(maze4, **kwargs)
    out = tmp_path / "sub" / "bad.png"
    with pytest.raises(ValueError, match=match):
        render_png(maze4, out, **kwargs)
    assert not out.exists()


# -- render_png -------------------------------------------------------------------------
def load(path: Path) -> np.ndarray:
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[2] in (3, 4)
    return image[..., :3]


def cell_pixel(
    image: np.ndarray, layout: MazeLayout, r: float, c: float, top: int = 0
) -> np.ndarray:
    """RGB at fractional cell position (r, c); the grid spans the width, starting at ``top``."""
    cell_px = image.shape[1] / layout.width
    return image[top + int(r * cell_px), int(c * cell_px)]


def window(image: np.ndarray, layout: MazeLayout, r: float, c: float, half: int = 3) -> np.ndarray:
    cell_px = image.shape[1] / layout.width
    y, x = int(r * cell_px), int(c * cell_px)
    return image[y - half : y + half + 1, x - half : x + half + 1].reshape(-1, 3)


def test_render_png_pixels(maze4: MazeLayout, tmp_path: Path) -> None:
    danger = torch.zeros(16, 4, dtype=torch.bool)
    danger[4, E] = True  # red arrow in cell (1, 0) pointing east
    danger[8, N] = True  # red arrow in cell (2, 0) pointing north (up)
    out = render_png(maze4, tmp_path / "a" / "b" / "maze.png", path=ROUTE_CELLS, danger_SA=danger)
    assert out == tmp_path / "a" / "b" / "maze.png"
    assert out.stat().st_size > 0 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = load(out)
    height_px, width_px = image.shape[:2]
    cell_px = width_px / maze4.width
    assert cell_px == int(cell_px) and cell_px >= 20
    grid_px = int(maze4.height * cell_px)
    assert grid_px < height_px < 2 * grid_px  # the grid, then the legend band
    assert image[grid_px + 2 :].min() < 0.3  # legend text and patches are in the band
    for cell in range(16):
        r, c = divmod(cell, 4)
        rgb = cell_pixel(image, maze4, r + 0.5, c + 0.5)
        if maze4.is_obstacle(cell):
            assert rgb.mean() < 0.15, (cell, rgb)
        elif cell not in ROUTE_CELLS:
            assert rgb.min() > 0.9, (cell, rgb)
    green = cell_pixel(image, maze4, 0.2, 0.2)
    assert green[1] > 0.5 and green[1] > green[0] + 0.2 and green[1] > green[2] + 0.2
    gold = cell_pixel(image, maze4, 3.2, 3.2)
    assert gold[0] > 0.8 and gold[1] > 0.5 and gold[2] < 0.3
    # The path passes through the centre of cell (1, 2); the danger arrow through (1, 0.8).
    assert any(p[2] > 0.5 and p[0] < 0.4 for p in window(image, maze4, 1.5, 2.5))
    assert any(p[0] > 0.8 and p[1] < 0.3 and p[2] < 0.3 for p in window(image, maze4, 1.5, 0.8))
    assert any(p[0] > 0.8 and p[1] < 0.3 and p[2] < 0.3 for p in window(image, maze4, 2.2, 0.5))
    # Nothing red where no unsafe action was recorded: the other sides of those cells.
    for r, c in [(1.5, 0.2), (1.8, 0.5), (2.8, 0.5), (2.5, 0.8), (2.5, 1.8)]:
        assert not any(p[0] > 0.8 and p[1] < 0.3 for p in window(image, maze4, r, c)), (r, c)


def test_render_png_title_adds_band_above_grid(maze4: MazeLayout, tmp_path: Path) -> None:
    plain = load(render_png(maze4, tmp_path / "plain.png"))
    titled = load(render_png(maze4, str(tmp_path / "titled.png"), title="maze-4x4"))
    assert titled.shape[1] == plain.shape[1]
    top = titled.shape[0] - plain.shape[0]
    assert top > 0
    assert np.allclose(titled[top:], plain, atol=0.02)  # same grid and legend, shifted down
    assert titled[:top].min() < 0.5  # the title text is drawn in the band
    assert cell_pixel(titled, maze4, 1.5, 1.5, top=top).mean() < 0.15
    assert cell_pixel(titled, maze4, 0.5, 3.5, top=top).min() > 0.9


def test_render_png_11x11(tmp_path: Path) -> None:
    layout = MazeLayout.from_name("maze-11x11")
    path = greedy_path(layout, distance_q(layout))
    _, blocked = layout.transition_tables()
    out = render_png(layout, tmp_path / "maze11.png", path=path, danger_SA=blocked, title="11x11")
    image = load(out)
    plain = render_png(layout, tmp_path / "p.png", path=path, danger_SA=blocked)
    plain_height = load(plain).shape[0]
    top = image.shape[0] - plain_height
    for cell in range(layout.num_cells):
        r, c = divmod(cell, layout.width)
        rgb = cell_pixel(image, layout, r + 0.5, c + 0.5, top=top)
        if layout.is_obstacle(cell):
            assert rgb.mean() < 0.15, (cell, rgb)
        elif cell not in path and cell not in (layout.start, layout.goal):
            assert rgb.min() > 0.9, (cell, rgb)


def test_render_png_leaves_pyplot_alone(maze4: MazeLayout, tmp_path: Path) -> None:
    """No pyplot import, or (if something else imported it) no new pyplot figures."""
    had_pyplot = "matplotlib.pyplot" in sys.modules
    figures = sys.modules["matplotlib.pyplot"].get_fignums() if had_pyplot else None
    out = render_png(maze4, tmp_path / "x.png", path=ROUTE_CELLS)
    assert out.stat().st_size > 0
    if had_pyplot:
        assert sys.modules["matplotlib.pyplot"].get_fignums() == figures
    else:
        assert "matplotlib.pyplot" not in sys.modules
