"""The greedy IoU associator: its sparse path on crowded frames gives the dense one's tracks."""

from __future__ import annotations

import pytest

from spot_framework.generic import iou_tracker as module
from spot_framework.generic.iou_tracker import IouTracker, IouTrackerConfig


@pytest.mark.parametrize(("seed", "min_iou"), [(0, 1e-6), (1, 0.3), (2, 1e-6)])
def test_the_overlapping_pairs_give_the_dense_matrixs_tracks(
    seed, min_iou, monkeypatch, clutter, tracked
):
    # beyond DENSE_LIMIT only the overlapping pairs are built; forced on every frame,
    # the tracks (boxes and ids) must be those of the whole matrix
    frames = clutter(seed, 90)

    def run(limit: int) -> list[tuple[list, list]]:
        monkeypatch.setattr(module, "DENSE_LIMIT", limit)
        config = IouTrackerConfig(min_iou=min_iou, max_age=2, min_hits=2)
        return tracked(IouTracker(config), frames)

    dense, sparse = run(10**12), run(0)
    assert dense == sparse
    assert sum(len(ids) for _, ids in dense) > 80  # crowded enough to test anything
