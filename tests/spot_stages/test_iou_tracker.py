"""The greedy IoU associator: its sparse path on crowded frames gives the dense one's tracks."""

from __future__ import annotations

import numpy as np
import pytest

from spot_framework.types import Detections, Motion
from spot_stages import iou_tracker as module
from spot_stages.iou_tracker import IouTracker, IouTrackerConfig


def _clutter(rng: np.random.Generator, count: int) -> np.ndarray:
    """Boxes of integer corners, many touching or overlapping, with ties of IoU."""
    corner = rng.integers(0, 60, (count, 2)).astype(float)
    size = rng.integers(1, 6, (count, 2)).astype(float)
    return np.concatenate([corner, corner + size], axis=1)


@pytest.mark.parametrize(("seed", "min_iou"), [(0, 1e-6), (1, 0.3), (2, 1e-6)])
def test_the_overlapping_pairs_give_the_dense_matrixs_tracks(seed, min_iou, monkeypatch):
    # beyond DENSE_LIMIT only the overlapping pairs are built; forced on every frame,
    # the tracks (boxes and ids) must be those of the whole matrix
    rng = np.random.default_rng(seed)
    frames = [_clutter(rng, int(rng.integers(0, 90))) for _ in range(25)]
    shift = np.array([[1, 0, 0.4], [0, 1, -0.3], [0, 0, 1]])
    motion = Motion(shift[None], np.array([True]))

    def run(limit: int) -> list[tuple[list, list]]:
        monkeypatch.setattr(module, "DENSE_LIMIT", limit)
        tracker = IouTracker(IouTrackerConfig(min_iou=min_iou, max_age=2, min_hits=2))
        out = []
        for boxes in frames:
            tracks = tracker.associate(Detections(boxes), motion)
            out.append((tracks.xyxy.tolist(), tracks.ids.tolist()))
        return out

    dense, sparse = run(10**12), run(0)
    assert dense == sparse
    assert sum(len(ids) for _, ids in dense) > 80  # crowded enough to test anything
