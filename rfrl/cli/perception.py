"""``rfrl perception {generate,eval,table4,queries}``: the few-shot failure predictor (paper Table 4)."""

from __future__ import annotations

import argparse
import json
from typing import Any

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    p = sub.add_parser("perception", help="the few-shot failure predictor: data, evaluation, Table 4")
    ps = p.add_subparsers(dest="perception_command", required=True)
    g = ps.add_parser("generate", help="render the train/val/test splits into the cache")
    g.add_argument("--cache-dir", default=None, help="default: ~/.cache/rfrl/perception")
    g.add_argument("--image-size", type=int, default=32)
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--force", action="store_true", help="re-render even if cached")
    g.add_argument("--instances", type=int, default=None, help="instances per category of every split (default 40/20/50)")
    g.add_argument("--negatives", type=int, default=None, help="no-obstacle views of every split (default 800/300/400)")
    e = ps.add_parser("eval", help="5-way 5-shot accuracy (95%% CI), open-set threshold, unsafe-action precision/recall")
    e.add_argument("--checkpoint", default=None, help="default: the shipped checkpoint")
    e.add_argument("--cache-dir", default=None)
    e.add_argument("--episodes", type=int, default=600)
    e.add_argument("--seed", type=int, default=2)
    e.add_argument("--mazes", nargs="*", default=["maze-4x4", "maze-11x11"], help="known mazes to score unsafe actions on")
    e.add_argument("--json", action="store_true", help="print one JSON object")
    t = ps.add_parser("table4", help="fp and rfrl with the predictor on both known mazes, paper values beside")
    t.add_argument("--checkpoint", default=None)
    t.add_argument("--runs", type=int, default=50)
    t.add_argument("--mazes", nargs="+", default=["maze-4x4", "maze-11x11"])
    t.add_argument("--json", action="store_true")
    t.add_argument("--out", default=None, help="also write the Markdown tables to this file")
    q = ps.add_parser("queries", help="draw the query set with predicted labels")
    q.add_argument("--checkpoint", default=None)
    q.add_argument("--out", default="docs/results/table4_queries.png")


def _eval(args: argparse.Namespace) -> dict[str, Any]:
    import torch

    from rfrl.perception.checkpoint import load_checkpoint
    from rfrl.perception.dataset import load_split
    from rfrl.perception.evaluation import (
        detection_metrics,
        episode_scores,
        few_shot_accuracy,
    )
    from rfrl.perception.known_maze import maze_metrics

    torch.set_num_threads(1)
    net, config = load_checkpoint(args.checkpoint)
    test = load_split("test", cache_dir=args.cache_dir, image_size=net.image_size)
    scores = episode_scores(net, test, episodes=args.episodes, n_query=15, n_negative=15, seed=args.seed)
    acc, ci = few_shot_accuracy(scores)
    tau = float(config["threshold"])
    return {
        "categories": list(test.names), "episodes": args.episodes, "way": 5, "shot": 5, "queries_per_class": 15,
        "accuracy": acc, "ci95": ci, "threshold": tau, "image_size": net.image_size,
        "views": detection_metrics(scores, tau),
        "mazes": {m: maze_metrics(m, checkpoint=args.checkpoint) for m in args.mazes},
    }


def run(args: argparse.Namespace) -> int:
    cmd = args.perception_command
    if cmd == "generate":
        from rfrl.perception.dataset import SPLIT_SIZES, generate

        sizes = {k: (args.instances or i, n if args.negatives is None else args.negatives) for k, (i, n) in SPLIT_SIZES.items()}
        for split, path in generate(args.cache_dir, image_size=args.image_size, seed=args.seed, sizes=sizes, force=args.force).items():
            print(f"{split}: {path}")
        return 0
    if cmd == "eval":
        r = _eval(args)
        if args.json:
            print(json.dumps(r, indent=2))
            return 0
        v = r["views"]
        print(f"5-way 5-shot accuracy on {', '.join(r['categories'])}: {100 * r['accuracy']:.2f} +- {100 * r['ci95']:.2f} % "
              f"(95% CI, {r['episodes']} episodes, 15 queries a class, {r['image_size']}px)")
        print(f"open set (threshold {r['threshold']:.3f}, calibrated on training categories): obstacle precision "
              f"{v['precision']:.3f}, recall {v['recall']:.3f}, empty-view false alarms {100 * v['false_positive_rate']:.2f} %")
        for maze, m in r["mazes"].items():
            print(f"unsafe actions on {maze}: precision {m['precision']:.3f}, recall {m['recall']:.3f} "
                  f"({m['true_positives']} TP, {m['false_positives']} FP, {m['false_negatives']} FN)")
        return 0
    if cmd == "table4":
        from rfrl.perception.table4 import format_table4, run_table4, write_table4

        if args.out:
            path, result = write_table4(
                args.out, runs=args.runs, mazes=args.mazes, checkpoint=args.checkpoint, progress=not args.json,
                command=f"rfrl perception table4 --runs {args.runs}",
            )
        else:
            result = run_table4(runs=args.runs, mazes=args.mazes, checkpoint=args.checkpoint, progress=not args.json)
        if args.json:
            print(json.dumps({"cells": result["cells"], "predictor": result["predictor"]}, indent=2))
        else:
            print(format_table4(result))
        return 0
    from rfrl.perception.figure import plot_queries
    from rfrl.perception.predictor import RelationPredictor

    stats = plot_queries(RelationPredictor.from_checkpoint(args.checkpoint), args.out)
    print(f"wrote {args.out}: {100 * stats['accuracy']:.1f} % of the 40 views classified right, "
          f"{100 * stats['detected']:.1f} % detected as obstacles")
    return 0
