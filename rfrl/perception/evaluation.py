"""Few-shot accuracy with a 95% confidence interval, and the open-set "no obstacle" threshold.

Open-set rule: a query shows an obstacle of class ``argmax_i r_i`` when its largest relation
score ``max_i r_i`` reaches the threshold ``tau``; below it the view shows no obstacle (empty
floor, or nothing past the maze's edge). :func:`calibrate_threshold` picks ``tau`` on
training-category data (never the test categories): among thresholds that flag at most
``max_false_positive`` of the no-obstacle views, the ones that detect the most objects, and
of those the middle of the interval.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from rfrl.perception.dataset import FewShotSplit, sample_episode
from rfrl.perception.relation_net import RelationNetwork

__all__ = ["EpisodeScores", "calibrate_threshold", "detection_metrics", "episode_scores", "few_shot_accuracy"]


@dataclass
class EpisodeScores:
    """Scores of many episodes' queries.

    Attributes:
        accuracy: ``[E]`` per-episode accuracy over the object queries (argmax of the scores).
        object_max: max relation score of every object query.
        object_correct: whether its argmax class is right.
        negative_max: max relation score of every no-obstacle query.
    """

    accuracy: np.ndarray
    object_max: np.ndarray
    object_correct: np.ndarray
    negative_max: np.ndarray


@torch.no_grad()
def episode_scores(
    net: RelationNetwork, split: FewShotSplit, *, episodes: int = 600, n_way: int = 5, k_shot: int = 5,
    n_query: int = 15, n_negative: int = 0, seed: int = 0,
) -> EpisodeScores:
    """Runs ``episodes`` test episodes (fixed by ``seed``) and collects the scores."""
    net.eval()
    rng = np.random.default_rng(seed)
    acc, omax, ocorrect, nmax = [], [], [], []
    for _ in range(episodes):
        support, query, labels, _ = sample_episode(split, rng, n_way=n_way, k_shot=k_shot, n_query=n_query, n_negative=n_negative)
        scores = net(support, query)
        best, pred = scores.max(1)
        known = labels >= 0
        correct = (pred == labels)[known]
        acc.append(correct.float().mean().item())
        omax.append(best[known].numpy())
        ocorrect.append(correct.numpy())
        nmax.append(best[~known].numpy())
    return EpisodeScores(np.array(acc), np.concatenate(omax), np.concatenate(ocorrect), np.concatenate(nmax))


def few_shot_accuracy(scores: EpisodeScores) -> tuple[float, float]:
    """``(mean accuracy, 95% confidence half-width)`` over the episodes (normal approximation)."""
    a = scores.accuracy
    return float(a.mean()), float(1.96 * a.std(ddof=1) / math.sqrt(len(a))) if len(a) > 1 else 0.0


def calibrate_threshold(scores: EpisodeScores, *, max_false_positive: float = 0.01) -> float:
    """The open-set threshold ``tau`` (see the module docstring) from calibration scores."""
    if not 0.0 <= max_false_positive < 1.0:
        raise ValueError(f"max_false_positive must lie in [0, 1), got {max_false_positive}")
    if len(scores.negative_max) == 0 or len(scores.object_max) == 0:
        raise ValueError("calibration needs both object and no-obstacle queries (n_negative > 0)")
    candidates = np.unique(np.concatenate([scores.object_max, scores.negative_max, [0.0, 1.0 + 1e-6]]))
    fpr = np.array([(scores.negative_max >= t).mean() for t in candidates])
    tpr = np.array([(scores.object_max >= t).mean() for t in candidates])
    ok = fpr <= max_false_positive
    best = tpr[ok].max()
    chosen = candidates[ok & (tpr == best)]
    # "score >= t" decides alike for every t in (the candidate below the lowest chosen, the
    # highest chosen]: take the middle of that interval
    high = float(chosen.max())
    below = candidates[candidates < chosen.min()]
    low = float(below.max()) if len(below) else 0.0
    return (low + high) / 2


def detection_metrics(scores: EpisodeScores, threshold: float) -> dict[str, float]:
    """Obstacle detection at ``threshold``: precision, recall and false-positive rate on no-obstacle views.

    A detection is an object query scoring at least ``threshold`` (its class need not be right:
    any recognised obstacle makes the action unsafe); a false alarm is a no-obstacle view that does.
    """
    tp = float((scores.object_max >= threshold).sum())
    fp = float((scores.negative_max >= threshold).sum())
    fn = float((scores.object_max < threshold).sum())
    return {
        "precision": tp / (tp + fp) if tp + fp else 1.0,
        "recall": tp / (tp + fn) if tp + fn else 1.0,
        "false_positive_rate": fp / len(scores.negative_max) if len(scores.negative_max) else 0.0,
        "open_set_accuracy": float(
            ((scores.object_max >= threshold) & scores.object_correct).sum() + (scores.negative_max < threshold).sum()
        ) / (len(scores.object_max) + len(scores.negative_max)),
    }
