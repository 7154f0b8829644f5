"""``rfrl render ENV --out FILE``: train one run and draw its greedy path and unsafe actions;
``rfrl render jaco --out FILE`` draws the simulated JACO2 arm stacking the blocks."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rfrl.envs.maze import MazeEnv
from rfrl.envs.maze_render import greedy_path, render_png, render_text
from rfrl.experiment import RunSpec, run_batch
from rfrl.methods import METHODS
from rfrl.registry import make_env

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser("render", help="train one run and render the maze, its greedy path and A_d; "
                       "or render the JACO2 arm stacking blocks (jaco)")
    p.add_argument("env", help="a maze env (maze-4x4, maze-11x11), a layout .txt file, or jaco")
    p.add_argument("--out", required=True, help="PNG file to write (jaco: .png strip or .gif animation)")
    p.add_argument("--order", default="ABCD", help="jaco: the blocks to place, in order (default ABCD)")
    p.add_argument("--method", default="rfrl", choices=list(METHODS))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--episodes", type=int, default=300)
    p.add_argument("--max-steps", type=int, default=1000)
    p.add_argument("--N", dest="history_length", type=int, default=3)


def _run_jaco(args: argparse.Namespace) -> int:
    # imported here: it needs PyBullet (rfrl[sim]), which the maze commands do not
    from rfrl.envs.jaco.episode_render import render_episode

    out = render_episode(Path(args.out), args.order)
    print(f"JACO2 stacking {args.order.upper()} (full motion, PyBullet tiny renderer)\nwrote {out}")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.env == "jaco":
        return _run_jaco(args)
    env = make_env(args.env, batch_size=1)
    if not isinstance(env, MazeEnv):
        raise ValueError(f"rfrl render draws mazes; {args.env!r} is a {type(env).__name__}")
    spec = RunSpec(args.method, seed=args.seed, history_length=args.history_length, max_steps=args.max_steps)
    result = run_batch(args.env, [spec], episodes=args.episodes)
    assert result.q_values is not None and result.unsafe is not None
    q, unsafe = result.q_values[0], result.unsafe[0]
    mask = ~unsafe if METHODS[args.method].masks else None
    path = greedy_path(env.layout, q, action_mask_SA=mask)
    record = result.records[0]
    title = (
        f"{env.layout.name} {args.method} seed {args.seed}: {len(path) - 1} moves, "
        f"{int(unsafe.sum())} unsafe, {record['budget_resets']} resets"
    )
    out = render_png(env.layout, Path(args.out), path=path, danger_SA=unsafe, title=title)
    print(render_text(env.layout, path=path, danger_SA=unsafe))
    print(f"{title}\nwrote {out}")
    return 0
