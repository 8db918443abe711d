"""Spot beats frame differencing on a jittering scene with small low-contrast movers."""

from __future__ import annotations

from spot_framework.bench import run_cell
from spot_framework.datasets.synthetic import SquaresOptions, SquaresSequence
from spot_framework.methods import load_method


def test_spot_beats_fd_under_camera_jitter():
    sequence = SquaresSequence(
        SquaresOptions(frames=40, size=160, squares=4, side=6, contrast=20, jitter=1.0, seed=5)
    )
    spot = run_cell(load_method("spot"), sequence, dataset="test")
    fd = run_cell(load_method("fd"), sequence, dataset="test")
    assert spot.status == fd.status == "ok"
    assert spot.f1 > fd.f1
    assert spot.f1 > 0.5
