"""The particle-filter associator keeps identities on simple motions."""

from __future__ import annotations

import numpy as np
import pytest

from spot_framework.types import Detections, Motion
from spot_stages.particle_filter import ParticleFilter, ParticleFilterConfig


def box(x, y, w=8, h=8):
    return [x, y, x + w, y + h]


def track(stage, detections_per_frame, motion=None):
    ids = []
    for boxes in detections_per_frame:
        tracks = stage.associate(Detections(np.array(boxes).reshape(-1, 4)), motion or Motion())
        ids.append(tracks.ids.tolist())
    return ids


def test_one_blob_moving_keeps_one_id():
    frames = [[box(10 + 2 * t, 20)] for t in range(50)]
    ids = track(ParticleFilter(), frames)
    assert all(len(i) == 1 for i in ids)
    assert {i[0] for i in ids} == {1}


def test_two_blobs_keep_two_ids():
    frames = [[box(10 + 2 * t, 20), box(100 - 2 * t, 80)] for t in range(30)]
    ids = track(ParticleFilter(), frames)
    assert all(sorted(i) == [1, 2] for i in ids)


def test_same_seed_same_ids_and_different_seed_may_differ():
    rng = np.random.default_rng(0)
    frames = [[box(*(rng.integers(0, 60, 2) + t)) for _ in range(4)] for t in range(20)]
    a = track(ParticleFilter(ParticleFilterConfig(seed=3)), frames)
    b = track(ParticleFilter(ParticleFilterConfig(seed=3)), frames)
    assert a == b


def test_camera_motion_is_followed():
    # the camera pans: the blob is still in the world but moves 9 px per frame in the image
    pan = Motion(np.array([[[1, 0, 9.0], [0, 1, 0], [0, 0, 1]]]), np.array([True]))
    frames = [[box(10 + 9 * t, 20, 6, 6)] for t in range(10)]
    ids = track(ParticleFilter(), frames, pan)
    assert {i[0] for i in ids} == {1}
    # without the homography, 9 px steps of a 6 px box never overlap: new ids each frame
    ids = track(ParticleFilter(), frames)
    assert len({i[0] for i in ids}) == 10


def test_max_age_and_min_hits():
    frames = [[box(10, 10)], [box(10, 10)], [], [box(10, 10)]]
    kept = track(ParticleFilter(ParticleFilterConfig(max_age=1)), frames)
    assert kept == [[1], [1], [], [1]]
    dropped = track(ParticleFilter(ParticleFilterConfig(max_age=0)), frames)
    assert dropped[-1] == [2]
    confirmed = track(ParticleFilter(ParticleFilterConfig(min_hits=2)), frames[:2])
    assert confirmed == [[], [1]]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_sparse_overlaps_give_the_dense_filters_tracks(seed, monkeypatch, clutter, tracked):
    # beyond DENSE_LIMIT the filter works on the overlapping pairs alone; forced on
    # every frame, it must give the very tracks of the dense (T, P, R) arrays
    from spot_stages import particle_filter as module

    frames = clutter(seed, 80)

    def run(limit: int) -> list[tuple[list, list]]:
        monkeypatch.setattr(module, "DENSE_LIMIT", limit)
        return tracked(ParticleFilter(ParticleFilterConfig(max_age=2, seed=seed)), frames)

    dense, sparse = run(10**12), run(0)
    assert dense == sparse
    assert sum(len(ids) for _, ids in dense) > 200  # crowded enough to test anything
