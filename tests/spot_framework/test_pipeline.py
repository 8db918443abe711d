"""The pipeline end to end on a tiny generated sequence."""

from __future__ import annotations

import numpy as np

from spot_framework import load_method, run_method
from spot_framework.geometry import iou_matrix


def test_fd_detects_a_low_contrast_moving_square_in_most_frames(squares):
    truth = squares.ground_truth
    method = load_method("fd")
    hits = frames_with_truth = 0
    for result in run_method(method, squares.frames()):
        gt = truth.for_frame(result.index)
        if result.index == 0:
            assert len(result.tracks) == 0  # nothing to difference against yet
            continue
        frames_with_truth += 1
        overlap = iou_matrix(gt.xyxy, result.tracks.xyxy)
        hits += int(np.all(overlap.max(axis=1, initial=0) > 0))
        assert len(result.detections) <= 6  # no clutter from the static texture
    assert frames_with_truth == squares.num_frames - 1
    assert hits >= 0.8 * frames_with_truth


def test_pipeline_is_lazy_and_timed(squares):
    pulled = []

    def frames():
        for frame in squares.frames():
            pulled.append(frame.index)
            yield frame

    results = run_method("fd", frames())
    first = next(results)
    assert pulled == [0]
    assert set(first.seconds) == {
        "preprocessor",
        "registration",
        "background",
        "denoiser",
        "regions",
        "associator",
    }


def test_observer_sees_every_frame(squares):
    seen = []

    class Spy:
        def on_frame(self, frame, preprocessed, result):
            seen.append((frame.index, preprocessed.ndim, len(result.detections)))

    list(run_method("fd", squares.frames(), observers=[Spy()]))
    assert [s[0] for s in seen] == list(range(squares.num_frames))
    assert all(ndim == 2 for _, ndim, _ in seen)


def test_bare_arrays_are_accepted(squares):
    images = [f.image for f in squares.frames()][:5]
    results = list(run_method("fd", images))
    assert [r.index for r in results] == [0, 1, 2, 3, 4]


def test_tracks_keep_ids_on_a_steady_square(squares):
    ids = []
    for result in run_method("fd", squares.frames()):
        if result.index >= 2:
            ids.append(set(result.tracks.ids.tolist()))
    # two squares, a handful of ids at most (fragmentation, not an id per frame)
    assert len(set().union(*ids)) <= 6
