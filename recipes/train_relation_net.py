"""Episodic training of the relation network on rfrl's rendered categories (paper section 3.2, Eq. 6-7).

Reproduces the failure predictor of the paper's Table 4 on data the project renders itself
(miniImageNet cannot be downloaded here): 5-way 5-shot episodes over the 40 training
categories, with no-obstacle views as extra queries whose target is all zeros, MSE on one-hot
labels, Adam (lr 1e-3, x0.5 every third of the episodes), gradient-norm clip 0.5. Afterwards
the open-set threshold is calibrated on the validation split (new instances of the training
categories) and the network is evaluated on the five held-out categories (600 episodes,
15 queries a class). The checkpoint and a JSON of config and metrics go to ``--out``.

    python recipes/train_relation_net.py --out rfrl/perception/weights/relation_net.pt
"""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict, dataclass, fields

import numpy as np
import torch

from rfrl.perception.checkpoint import (
    DEFAULT_CHECKPOINT,
    load_checkpoint,
    read_metadata,
    save_checkpoint,
)
from rfrl.perception.dataset import load_split, sample_episode
from rfrl.perception.evaluation import (
    calibrate_threshold,
    detection_metrics,
    episode_scores,
    few_shot_accuracy,
)
from rfrl.perception.relation_net import RelationNetwork, relation_loss


@dataclass
class Args:
    out: str = str(DEFAULT_CHECKPOINT)
    """where the checkpoint (.pt) and its JSON go"""
    image_size: int = 32
    """side of the rendered images (pixels)"""
    episodes: int = 3000
    """training episodes (at most; see minutes)"""
    minutes: float = 15.0
    """wall-clock limit of the training loop"""
    n_way: int = 5
    """classes an episode"""
    k_shot: int = 5
    """support images a class"""
    n_query: int = 6
    """query images a class"""
    n_negative: int = 6
    """no-obstacle queries an episode (all-zero targets)"""
    lr: float = 1e-3
    """Adam learning rate"""
    flip: int = 0
    """1: mirror each training image left-right with probability 0.5 (augmentation)"""
    seed: int = 0
    """seed of the network's initialisation and of the episodes"""
    threads: int = 1
    """torch threads (one: the CPU is shared; more threads spin-wait under contention)"""
    eval_episodes: int = 600
    """test episodes of the final evaluation"""
    calibration_episodes: int = 200
    """validation episodes the open-set threshold is calibrated on"""
    eval_queries: int = 15
    """queries a class (and no-obstacle queries) of the calibration and test episodes"""
    cache_dir: str | None = None
    """where the rendered splits are cached (default ~/.cache/rfrl/perception)"""
    init: str | None = None
    """continue training from this checkpoint (its episodes add to this run's)"""


def parse(argv: list[str] | None = None) -> Args:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f in fields(Args):
        kind = float if f.type == "float" else int if f.type == "int" else str
        p.add_argument(f"--{f.name.replace('_', '-')}", type=kind, default=f.default)
    return Args(**vars(p.parse_args(argv)))


def main(argv: list[str] | None = None) -> dict:
    args = parse(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)

    # -- data -------------------------------------------------------------------------
    t0 = time.perf_counter()
    train, val, test = (load_split(s, cache_dir=args.cache_dir, image_size=args.image_size) for s in ("train", "val", "test"))
    print(f"data: {len(train.names)} training categories, {len(test.names)} test ({', '.join(test.names)}), "
          f"{args.image_size}px, ready in {time.perf_counter() - t0:.1f}s")

    # -- episodic training ------------------------------------------------------------
    net = RelationNetwork(args.image_size)
    previous = {"episodes": 0, "train_seconds": 0.0, "train_cpu_seconds": 0.0}
    first_losses: list[float] = []
    before: dict = {}
    init_config: dict = {}
    if args.init:  # continue (or, with --episodes 0, only recalibrate and re-evaluate)
        net, init_config = load_checkpoint(args.init)
        before = read_metadata(args.init)["metrics"]
        previous.update({k: before.get(k, 0) for k in previous})
        first_losses = [before["loss_first_100"]] if "loss_first_100" in before else []
    opt = torch.optim.Adam(net.parameters(), lr=args.lr)
    sched = torch.optim.lr_scheduler.StepLR(opt, step_size=max(1, args.episodes // 3), gamma=0.5)
    t0, c0, losses, episode = time.perf_counter(), time.process_time(), [], 0
    while episode < args.episodes and time.perf_counter() - t0 < args.minutes * 60:
        net.train()
        support, query, labels, _ = sample_episode(
            train, rng, n_way=args.n_way, k_shot=args.k_shot, n_query=args.n_query, n_negative=args.n_negative
        )
        if args.flip:  # a mirrored view is as plausible as the view itself
            support, query = (torch.where(torch.rand(*x.shape[:-3], 1, 1, 1) < 0.5, x.flip(-1), x) for x in (support, query))
        loss = relation_loss(net(support, query), labels)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 0.5)
        opt.step()
        sched.step()
        losses.append(loss.item())
        episode += 1
        if episode % 100 == 0:
            print(f"episode {episode}: loss {np.mean(losses[-100:]):.4f} ({time.perf_counter() - t0:.0f}s)", flush=True)
    train_seconds, train_cpu = time.perf_counter() - t0, time.process_time() - c0

    # -- calibration (training categories, new instances) and test ---------------------
    q = args.eval_queries
    cal = episode_scores(net, val, episodes=args.calibration_episodes, n_query=q, n_negative=q, seed=args.seed + 1)
    tau = calibrate_threshold(cal)
    scores = episode_scores(net, test, episodes=args.eval_episodes, n_query=q, n_negative=q, seed=args.seed + 2)
    acc, ci = few_shot_accuracy(scores)
    metrics = {
        "episodes": episode + previous["episodes"], "train_seconds": round(train_seconds + previous["train_seconds"], 1),
        "train_cpu_seconds": round(train_cpu + previous["train_cpu_seconds"], 1),
        "loss_first_100": float(np.mean(first_losses or losses[:100])),
        "loss_last_100": float(np.mean(losses[-100:])) if losses else before.get("loss_last_100"),
        "val_accuracy": few_shot_accuracy(cal)[0], "test_accuracy": acc, "test_ci95": ci,
        "test_episodes": args.eval_episodes, "threshold": tau,
        **{f"test_{k}": v for k, v in detection_metrics(scores, tau).items()},
    }
    config = {**asdict(args), "threshold": tau}
    if args.init and episode == 0:  # only recalibrated and re-evaluated: the training settings are the checkpoint's
        config = {**init_config, **{k: config[k] for k in ("calibration_episodes", "eval_episodes", "eval_queries")}, "threshold": tau}
    for key in ("out", "cache_dir", "init"):
        config.pop(key)
    save_checkpoint(args.out, net, config, metrics)
    print(f"5-way 5-shot test accuracy {100 * acc:.2f} +- {100 * ci:.2f} % ({args.eval_episodes} episodes), "
          f"threshold {tau:.3f}, {episode} episodes in {train_seconds:.0f}s; wrote {args.out}")
    return metrics


if __name__ == "__main__":
    main()
