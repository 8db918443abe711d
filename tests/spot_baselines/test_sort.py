"""SORT keeps identities through constant motion, short gaps and a simple crossing."""

from __future__ import annotations

import numpy as np

from spot_baselines.sort import Sort, SortConfig
from spot_framework.types import Detections, Motion


def box(x, y, w=10, h=10):
    return [x, y, x + w, y + h]


def run(stage, frames):
    out = []
    for boxes in frames:
        tracks = stage.associate(Detections(np.array(boxes, float).reshape(-1, 4)), Motion())
        out.append(dict(zip(tracks.ids.tolist(), tracks.xyxy.tolist(), strict=True)))
    return out


def test_constant_velocity_blob_keeps_one_id():
    frames = [[box(10 + 3 * t, 20 + 1 * t)] for t in range(40)]
    tracks = run(Sort(), frames)
    ids = {i for frame in tracks for i in frame}
    assert ids == {1}
    assert all(len(frame) == 1 for frame in tracks)


def test_id_survives_a_three_frame_gap():
    frames = [[box(10 + 3 * t, 20)] if not 15 <= t < 18 else [] for t in range(30)]
    tracks = run(Sort(SortConfig(max_age=3)), frames)
    assert {i for frame in tracks for i in frame} == {1}
    assert tracks[16] == {}  # nothing reported while unseen
    # the prediction carried the track across the gap: once re-confirmed (min_hits
    # frames in a row, as SORT does) it is reported again with the same id
    assert list(tracks[20]) == [1]


def test_two_crossing_blobs_keep_their_ids():
    frames = [[box(10 + 4 * t, 50), box(130 - 4 * t, 52)] for t in range(30)]
    tracks = run(Sort(), frames)
    first = tracks[3]
    left_id = min(first, key=lambda i: first[i][0])
    right_id = max(first, key=lambda i: first[i][0])
    last = tracks[-1]
    assert set(last) == {left_id, right_id}
    assert last[left_id][0] > last[right_id][0]  # they crossed, each keeping its id
