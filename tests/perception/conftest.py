"""Shared fixtures: tiny rendered splits (24-pixel images) in a temporary cache."""

from __future__ import annotations

import pytest
import torch

from rfrl.perception.dataset import render_split

TINY = 24


@pytest.fixture(scope="session", autouse=True)
def _few_threads() -> None:
    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def tiny_train():
    return render_split("train", instances=7, negatives=16, image_size=TINY, seed=5)


@pytest.fixture(scope="session")
def tiny_test():
    return render_split("test", instances=8, negatives=16, image_size=TINY, seed=5)
