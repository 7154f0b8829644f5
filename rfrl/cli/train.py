"""``rfrl train ENV``: the four methods on one env, batched over seeds, as a table or JSON."""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from rfrl.experiment import RunSpec, run_batch
from rfrl.methods import METHODS
from rfrl.registry import ENV_GROUP, LEARNER_GROUP, load, names, register
from rfrl.stats import summarize

__all__ = ["CONVERGENCE", "METRICS", "add_parser", "run", "summarize_runs"]

#: The columns of the printed table (record fields).
METRICS: tuple[str, ...] = ("resets", "failures", "recoveries", "episodes", "total_steps")

CONVERGENCE = (
    "converged at episode e = the first of {k} consecutive episodes after each of which the "
    "greedy policy (masked where the method masks, ties to the lowest action) walks the "
    "slip-free maze from S to G on a shortest path (slip > 0: its exact expected discounted "
    "return from S is within 0.02 of the optimal value); "
    "resets, failures, episodes and total steps are counted up to e (up to the budget when a "
    "run does not converge)"
)


def _probability(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must lie in [0, 1], got {text}")
    return value


def _non_negative(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def add_parser(sub: Any) -> None:
    p = sub.add_parser("train", help="train the methods on an env and print a table")
    p.add_argument(
        "env",
        help="a registered env (maze-4x4, maze-11x11, ...), a maze layout .txt file, or gym:ENV_ID "
        "for a Gymnasium env with discrete actions (needs --failure-reward or --failure-on-terminate)",
    )
    p.add_argument("--method", default="all", choices=[*METHODS, "all"], help="method to train (default: all four)")
    p.add_argument("--seeds", type=_positive, default=10, help="runs per method (default 10)")
    p.add_argument("--seed", type=int, default=0, help="first seed (runs use seed, seed+1, ...)")
    p.add_argument("--N", dest="history_length", type=_non_negative, default=3, help="recovery limit N (default 3)")
    p.add_argument("--max-steps", type=_positive, default=None, help="step budget of an episode (default: the env's)")
    p.add_argument("--episodes", type=_positive, default=1000, help="episode budget of a run (default 1000)")
    p.add_argument("--slip", type=_probability, default=0.0, help="slip probability (0.2 = the paper's 0.8/0.1/0.1)")
    p.add_argument("--epsilon", type=_probability, default=0.1, help="exploration rate (default 0.1)")
    p.add_argument("--alpha", type=float, default=None, help="learning rate (default: the env's, 0.5 for the mazes)")
    p.add_argument("--gamma", type=_probability, default=0.9, help="discount (default 0.9)")
    p.add_argument("--learner", default="tabular-q", help="a registered learner: tabular-q (default), dqn, ... (rfrl plugins)")
    p.add_argument("--learner-options", default=None, metavar="JSON",
                   help='keyword options of the learner, over the env\'s own defaults for it (dqn: the preset '
                        '"maze" on mazes, "blocks", "jaco"; docs/results/dqn.md), e.g. \'{"lr": 0.1}\' or '
                        '\'{"preset": "maze", "hidden": [64]}\'')
    p.add_argument("--converge-k", type=_positive, default=5, help="consecutive greedy successes that define convergence")
    gym = p.add_argument_group("Gymnasium envs (gym:ENV_ID)")
    gym.add_argument("--env-kwargs", default=None, metavar="JSON", help='keyword arguments of gymnasium.make, e.g. \'{"is_slippery": false}\'')
    rule = gym.add_mutually_exclusive_group()
    rule.add_argument("--failure-reward", type=float, default=None, metavar="R", help="a step with reward R is a failure (the paper's Eq. 2)")
    rule.add_argument("--failure-on-terminate", action="store_true", help="a termination without a positive reward is a failure")
    gym.add_argument("--layout-seed", type=int, default=None, help="reseed every reset with this (MiniGrid: default 0, one layout)")
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout instead of a table")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def summarize_runs(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Mean, std and 95% CI of every numeric record field over runs."""
    keys = dict.fromkeys(k for r in records for k in r)
    out: dict[str, Any] = {"mean": {}, "std": {}, "ci95": {}}
    for key in keys:
        values = [r.get(key) for r in records]
        numbers = [float(v) for v in values if isinstance(v, (int, float)) and not isinstance(v, str)]
        if not numbers or len(numbers) != sum(v is not None for v in values):
            continue  # not a numeric field
        # fields that are None for some runs (steps to converge of unconverged runs) are
        # summarized over the runs that have them
        s = summarize(numbers)
        out["mean"][key], out["std"][key], out["ci95"][key] = s.mean, s.std, [s.low, s.high]
    out["mean"]["converged_fraction"] = sum(bool(r["converged"]) for r in records) / len(records)
    return out


def _cell(mean: float, std: float, ci: list[float]) -> str:
    return f"{mean:.1f} ± {std:.1f} [{ci[0]:.1f}, {ci[1]:.1f}]"


def format_table(document: dict[str, Any]) -> str:
    """The human-readable table of a ``train`` result document."""
    cfg = document["config"]
    learner = cfg.get("learner", "tabular-q")
    # α is the tabular learning rate; another learner names its own options
    rate = f"α={cfg['alpha']}" if learner == "tabular-q" else f"learner {learner} {cfg.get('learner_options') or {}}"
    lines = [
        (f"{document['env']}: {cfg['seeds']} seeds a method, N={cfg['history_length']}, "
         f"max steps {cfg['max_steps']}, ε={cfg['epsilon']} {rate} γ={cfg['gamma']}, "
         f"slip {cfg['slip']}, budget {cfg['episodes']} episodes ({document['wall_seconds']:.1f} s)"),
        "cells: mean ± std [95% CI] over seeds",
    ]
    header = ["method", *METRICS, "converged"]
    rows = [header]
    for name, result in document["methods"].items():
        row = [name]
        for metric in METRICS:
            row.append(_cell(result["mean"][metric], result["std"][metric], result["ci95"][metric]))
        row.append(f"{100 * result['mean']['converged_fraction']:.0f}%")
        rows.append(row)
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    for i, row in enumerate(rows):
        lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip())
        if i == 0:
            lines.append("  ".join("-" * w for w in widths))
    lines.append(CONVERGENCE.format(k=cfg["converge_k"]))
    return "\n".join(lines)


#: A maze layout file gets the built-in mazes' DQN settings.
_LAYOUT_FILE_OPTIONS: dict[str, dict[str, Any]] = {"dqn": {"preset": "maze"}}


def _json_object(text: str | None, flag: str) -> dict[str, Any] | None:
    if text is None:
        return None
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise ValueError(f"{flag} is not valid JSON ({err}): {text!r}") from None
    if not isinstance(value, dict):
        raise ValueError(f"{flag} must be a JSON object, got {text!r}")
    return value


def _gym_factory(args: argparse.Namespace, methods: list[str]) -> Any:
    """Registers ``gym:ENV_ID`` for this process, with the failure rule of the command line."""
    from rfrl.envs.gymnasium_env import GYM_PREFIX, gym_env_factory

    env_id = args.env[len(GYM_PREFIX):]
    if not env_id:
        raise ValueError("gym: needs a Gymnasium id, e.g. gym:FrozenLake-v1")
    if args.failure_reward is None and not args.failure_on_terminate:
        raise ValueError(
            f"{args.env}: say what a failure is, with --failure-reward R (a step with reward R "
            "fails) or --failure-on-terminate (a termination without a positive reward fails)"
        )
    kwargs = _json_object(args.env_kwargs, "--env-kwargs")
    factory = gym_env_factory(
        env_id, failure_reward=args.failure_reward, failure_on_terminate=args.failure_on_terminate,
        env_kwargs=kwargs, layout_seed=args.layout_seed,
    )
    recovering = [m for m in methods if METHODS[m].recovers]
    if recovering and not factory.supports_recovery:
        raise ValueError(
            f"{env_id} has no state protocol (get_state/set_state, toy-text or MiniGrid), so "
            f"multi-state recovery cannot restore it: {', '.join(recovering)} need(s) it; "
            "train it with --method fp or --method standard"
        )
    register(ENV_GROUP, args.env, factory)
    return factory


def run(args: argparse.Namespace) -> int:
    env = args.env
    factory = None
    methods = list(METHODS) if args.method == "all" else [args.method]
    if env.startswith("gym:"):
        factory = _gym_factory(args, methods)
    elif args.failure_reward is not None or args.failure_on_terminate or args.env_kwargs or args.layout_seed is not None:
        raise ValueError("--failure-reward, --failure-on-terminate, --env-kwargs and --layout-seed apply to gym:ENV_ID envs only")
    elif env not in names(ENV_GROUP) and env.endswith(".txt"):
        from rfrl.envs.maze_layout import MazeLayout

        MazeLayout.from_file(env)  # a clear error for a missing or malformed file
    else:
        factory = load(ENV_GROUP, env)  # a clear error for an unknown or broken plugin
    if args.alpha is None:
        args.alpha = float(getattr(factory, "default_alpha", 0.5))
    if not 0.0 < args.alpha <= 1.0:
        raise ValueError(f"--alpha must lie in (0, 1], got {args.alpha}")
    max_steps = args.max_steps
    if max_steps is None:
        max_steps = int(getattr(factory, "default_max_steps", 200))
    specs = [
        RunSpec(
            method=m, seed=args.seed + i, history_length=args.history_length, max_steps=max_steps,
            epsilon=args.epsilon, alpha=args.alpha, gamma=args.gamma, slip=args.slip,
        )
        for m in methods
        for i in range(args.seeds)
    ]
    # the env's settings for this learner (a maze's DQN preset), under the user's options
    defaults = getattr(factory, "default_learner_options", _LAYOUT_FILE_OPTIONS if factory is None else {})
    learner_options = {**defaults.get(args.learner, {}), **(_json_object(args.learner_options, "--learner-options") or {})}
    learner_options = learner_options or None
    load(LEARNER_GROUP, args.learner)  # a clear error for an unknown learner, before any env is built
    start = time.perf_counter()
    result = run_batch(
        env, specs, episodes=args.episodes, converge_k=args.converge_k,
        progress=not args.no_progress and sys.stderr.isatty() or False,
        description=f"{env} ({len(specs)} runs)", learner=args.learner, learner_options=learner_options,
    )
    wall = time.perf_counter() - start
    document: dict[str, Any] = {
        "env": env,
        "config": {
            "methods": methods, "seeds": args.seeds, "first_seed": args.seed,
            "history_length": args.history_length, "max_steps": max_steps, "episodes": args.episodes,
            "epsilon": args.epsilon, "alpha": args.alpha, "gamma": args.gamma, "slip": args.slip,
            "converge_k": args.converge_k, "learner": args.learner,
            **({"learner_options": learner_options} if learner_options else {}),
        },
        "convergence": CONVERGENCE.format(k=args.converge_k),
        **(
            {"gym": {"failure": factory.failure_rule, "state_protocol": factory.protocol_name,
                     "env_kwargs": json.loads(args.env_kwargs or "{}")}}
            if hasattr(factory, "failure_rule") else {}
        ),
        "wall_seconds": wall,
        "methods": {},
    }
    for m in methods:
        records = [dict(r, seed=s.seed) for r, s in zip(result.records, specs) if s.method == m]
        document["methods"][m] = {**summarize_runs(records), "runs": records}
    if args.json:
        json.dump(document, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print(format_table(document))
    return 0
