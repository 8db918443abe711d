"""Spot beats frame differencing on jittering scenes with small low-contrast movers."""

from __future__ import annotations

import pytest

from spot_framework.bench import run_cell
from spot_framework.datasets import open_dataset
from spot_framework.methods import load_method


@pytest.mark.parametrize(
    "spec",
    [
        "synthetic-viso:frames=30,size=256,seed=4",
        "synthetic-viso:frames=30,size=256,seed=5,jitter=0.6",
    ],
)
def test_spot_beats_fd_under_camera_jitter(spec):
    (sequence,) = open_dataset(spec).sequences()
    spot = run_cell(load_method("spot"), sequence, dataset=spec)
    fd = run_cell(load_method("fd"), sequence, dataset=spec)
    assert spot.status == fd.status == "ok"
    assert spot.scores["f1"] > fd.scores["f1"] + 0.3
    # F1 0.833 and 0.437 with the defaults chosen over the scene family (0.821 and 0.788
    # with the earlier ones): the second sequence is one where they lose precision
    # (benchmarks/results/accuracy.md, "Spot's defaults over the scene family")
    assert spot.scores["f1"] > 0.4
