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


def _pulled_from(squares, pulled):
    """The sequence's frames, noting each index as the pipeline pulls it."""
    for frame in squares.frames():
        pulled.append(frame.index)
        yield frame


def test_pipeline_is_lazy_and_timed(squares):
    pulled = []
    results = load_method("fd").pipeline().run(_pulled_from(squares, pulled), overlap=False)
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


def _same_results(a, b):
    assert a.index == b.index
    assert np.array_equal(a.motion.homographies, b.motion.homographies)
    assert np.array_equal(a.foreground.mask, b.foreground.mask)
    assert np.array_equal(a.mask, b.mask)
    assert np.array_equal(a.detections.xyxy, b.detections.xyxy)
    assert np.array_equal(a.tracks.xyxy, b.tracks.xyxy)
    assert np.array_equal(a.tracks.ids, b.tracks.ids)


def test_overlap_gives_the_serial_runs_results_and_looks_one_frame_ahead(squares):
    pulled = []
    method = load_method("spot-plus")  # stateful stages in front (registration) and after
    serial = list(method.pipeline().run(squares.frames(), overlap=False))
    overlapped = method.pipeline().run(_pulled_from(squares, pulled), overlap=True)
    first = next(overlapped)
    assert pulled[0] == 0 and len(pulled) <= 2  # frame 1 may be in flight, no more
    rest = list(overlapped)
    assert len(rest) + 1 == len(serial) == squares.num_frames
    assert sum(len(r.tracks) for r in serial) > 0  # something to compare
    for a, b in zip(serial, [first, *rest], strict=True):
        _same_results(a, b)


class _Failing:
    """Frames whose registration, or whose reading, fails at ``at``."""

    def __init__(self, squares, at):
        self.squares, self.at = squares, at

    def frames(self):
        for frame in self.squares.frames():
            if frame.index == self.at:
                raise OSError(f"frame {self.at} is unreadable")
            yield frame


def test_overlap_raises_a_reading_error_after_the_frames_before_it(squares):
    for overlap in (False, True):
        results = load_method("fd").pipeline().run(_Failing(squares, 4).frames(), overlap=overlap)
        got = []
        try:
            for result in results:
                got.append(result.index)
        except OSError as error:
            assert "frame 4 is unreadable" in str(error)
        assert got == [0, 1, 2, 3], overlap


def test_overlap_raises_a_registration_error_with_its_own_traceback(squares):
    import traceback

    pipeline = load_method("fd").pipeline()

    def fails(image):
        if fails.calls == 3:
            raise ValueError("registration broke")
        fails.calls += 1
        return original(image)

    original = pipeline.stages["registration"].register
    fails.calls = 0
    pipeline.stages["registration"].register = fails
    got = []
    try:
        for result in pipeline.run(squares.frames(), overlap=True, reset=False):
            got.append(result.index)
    except ValueError as error:
        innermost = traceback.extract_tb(error.__traceback__)[-1]
        assert innermost.name == "fails"  # where it was raised, as run_cell reports it
    else:
        raise AssertionError("the registration's error was not raised")
    assert got == [0, 1, 2]


def test_overlap_stopped_early_leaves_no_thread_running(squares):
    import threading

    pipeline = load_method("spot").pipeline()
    results = pipeline.run(squares.frames(), overlap=True)
    next(results)
    next(results)
    results.close()  # the consumer stops: the frame in flight ends first
    names = [t.name for t in threading.enumerate()]
    assert "spot-pipeline-front" not in names
    again = list(pipeline.run(squares.frames(), overlap=True))  # reset, reused: the same
    serial = list(load_method("spot").pipeline().run(squares.frames(), overlap=False))
    for a, b in zip(serial, again, strict=True):
        _same_results(a, b)


def test_overlap_by_default_only_where_the_front_costs_enough(squares, monkeypatch):
    import os
    import threading

    from spot_framework import pipeline as pipeline_module
    from spot_framework.jobs import opencv_threads

    def fronts_seen(results):
        seen = set()
        for _ in results:
            seen |= {t.name for t in threading.enumerate()}
        return "spot-pipeline-front" in seen

    with opencv_threads(2):
        # fd on 96 px frames: no registration, a preprocessing of microseconds
        assert not fronts_seen(load_method("fd").pipeline().run(squares.frames()))
        monkeypatch.setattr(pipeline_module, "OVERLAP_FROM", 0.0)
        overlapped = fronts_seen(load_method("fd").pipeline().run(squares.frames()))
        assert overlapped == ((os.cpu_count() or 1) > 1)
    with opencv_threads(1):  # a budget of one thread: never
        assert not fronts_seen(load_method("fd").pipeline().run(squares.frames()))


def test_an_observing_registration_gets_the_mask_of_two_frames_before_serial_or_overlapped(
    squares,
):
    method = load_method("mog2+reg")  # generic.flow observes the foreground
    runs = {}
    for overlap in (False, True):
        pipeline = method.pipeline()
        registration = pipeline.stages["registration"]
        observe, register = registration.observe_foreground, registration.register
        pending: list[np.ndarray] = []
        seen: list[np.ndarray | None] = []  # per frame registered: the mask it was handed

        def observing(mask, observe=observe, pending=pending):
            pending.append(mask.copy())
            observe(mask)

        def registering(image, register=register, pending=pending, seen=seen):
            seen.append(pending.pop() if pending else None)
            return register(image)

        registration.observe_foreground, registration.register = observing, registering
        runs[overlap] = (list(pipeline.run(squares.frames(), overlap=overlap)), seen)
    for overlap, (results, seen) in runs.items():
        assert len(seen) == len(results) == squares.num_frames
        assert seen[0] is None and seen[1] is None, overlap
        for n in range(2, len(results)):
            assert np.array_equal(seen[n], results[n - 2].mask), (overlap, n)
    assert any(r.mask.any() for r in runs[False][0])  # masks worth handing on
    for a, b in zip(runs[False][0], runs[True][0], strict=True):
        _same_results(a, b)
