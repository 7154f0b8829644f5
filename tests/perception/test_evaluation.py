from __future__ import annotations

import numpy as np
import pytest

from rfrl.perception.evaluation import (
    EpisodeScores,
    calibrate_threshold,
    detection_metrics,
    episode_scores,
    few_shot_accuracy,
)
from rfrl.perception.relation_net import RelationNetwork


def _scores(objects, negatives, correct=None, accuracy=(1.0,)):
    objects = np.asarray(objects, dtype=float)
    return EpisodeScores(np.asarray(accuracy), objects, np.ones(len(objects), bool) if correct is None else np.asarray(correct),
                         np.asarray(negatives, dtype=float))


def test_separated_scores_give_a_threshold_between_them():
    s = _scores([0.7, 0.8, 0.9], [0.1, 0.2, 0.3])
    tau = calibrate_threshold(s, max_false_positive=0.0)
    assert 0.3 < tau <= 0.7
    m = detection_metrics(s, tau)
    assert m["precision"] == m["recall"] == 1.0 and m["false_positive_rate"] == 0.0


def test_overlap_keeps_false_alarms_under_the_limit():
    rng = np.random.default_rng(0)
    s = _scores(rng.uniform(0.3, 1.0, 500), rng.uniform(0.0, 0.5, 500))
    tau = calibrate_threshold(s, max_false_positive=0.01)
    assert (s.negative_max >= tau).mean() <= 0.01
    assert 0.45 < tau < 0.55


def test_calibration_needs_both_kinds_and_a_sane_limit():
    with pytest.raises(ValueError, match="n_negative"):
        calibrate_threshold(_scores([0.5], []))
    with pytest.raises(ValueError, match="max_false_positive"):
        calibrate_threshold(_scores([0.5], [0.1]), max_false_positive=1.5)


def test_accuracy_has_a_normal_95_interval():
    acc = np.array([0.8, 0.9, 1.0, 0.9])
    mean, ci = few_shot_accuracy(_scores([0.5], [0.1], accuracy=acc))
    assert mean == pytest.approx(0.9)
    assert ci == pytest.approx(1.96 * acc.std(ddof=1) / 2)


def test_episode_scores_are_seeded(tiny_test):
    net = RelationNetwork(24)
    a = episode_scores(net, tiny_test, episodes=3, k_shot=2, n_query=3, n_negative=2, seed=4)
    b = episode_scores(net, tiny_test, episodes=3, k_shot=2, n_query=3, n_negative=2, seed=4)
    np.testing.assert_array_equal(a.object_max, b.object_max)
    assert a.accuracy.shape == (3,) and a.object_max.shape == (45,) and a.negative_max.shape == (6,)
