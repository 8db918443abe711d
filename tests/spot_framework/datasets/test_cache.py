"""FrameCache: a sequence's frames are read once and replayed, unchanged, within a budget."""

from __future__ import annotations

import numpy as np

from spot_framework.datasets import open_dataset
from spot_framework.datasets.cache import FrameCache

SPEC = "synthetic-squares:frames=5,size=32"


class Counting:
    """A sequence that counts how often its frames are read."""

    def __init__(self, spec: str = SPEC) -> None:
        (self.inner,) = open_dataset(spec).sequences()
        self.reads = 0

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def frames(self):
        self.reads += 1
        yield from self.inner.frames()


def images(frames):
    return [f.image.copy() for f in frames]


def test_a_second_pass_replays_the_same_frames_without_reading():
    sequence, cache = Counting(), FrameCache()
    cached = cache.wrap(sequence, "a")
    first = images(cached.frames())
    second = [f for f in cached.frames()]
    assert sequence.reads == 1 and cache.passes == 1
    assert [f.index for f in second] == list(range(5))
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b.image)
    assert cached.num_frames == 5 and cached.name == sequence.inner.name
    np.testing.assert_array_equal(cached.ground_truth.xyxy, sequence.inner.ground_truth.xyxy)


def test_a_consumer_writing_into_its_frames_changes_nothing_stored():
    cache = FrameCache()
    cached = cache.wrap(Counting(), "a")
    reference = images(cached.frames())
    for frame in cached.frames():
        frame.image[:] = 0
    for a, b in zip(reference, cached.frames(), strict=True):
        np.testing.assert_array_equal(a, b.image)


def test_a_sequence_over_the_limit_is_read_every_time():
    sequence = Counting()
    frame_bytes = next(sequence.inner.frames()).image.nbytes
    cache = FrameCache(limit=3 * frame_bytes)  # 5 frames do not fit
    cached = cache.wrap(sequence, "a")
    for _ in range(3):
        assert len(images(cached.frames())) == 5
    assert sequence.reads == 3 and cache.nbytes == 0


def test_an_interrupted_pass_is_not_kept():
    sequence, cache = Counting(), FrameCache()
    cached = cache.wrap(sequence, "a")
    for frame in cached.frames():
        if frame.index == 2:
            break
    assert len(images(cached.frames())) == 5
    assert sequence.reads == 2  # the broken pass was not stored; the complete one is
    images(cached.frames())
    assert sequence.reads == 2


def test_the_least_recently_used_sequence_leaves_first():
    a, b = Counting(), Counting("synthetic-squares:frames=5,size=32,seed=9")
    frame_bytes = next(a.inner.frames()).image.nbytes
    cache = FrameCache(limit=8 * frame_bytes)  # room for one sequence of 5 frames
    images(cache.wrap(a, "a").frames())
    images(cache.wrap(b, "b").frames())  # evicts a
    images(cache.wrap(b, "b").frames())
    images(cache.wrap(a, "a").frames())
    assert (a.reads, b.reads) == (2, 1)


def test_the_limit_comes_from_the_environment(monkeypatch):
    import pytest

    from spot_framework.errors import UsageError

    monkeypatch.setenv("SPOT_FRAMEWORK_FRAME_CACHE_MB", "0")
    sequence = Counting()
    cached = FrameCache().wrap(sequence, "a")
    images(cached.frames())
    images(cached.frames())
    assert sequence.reads == 2  # off
    monkeypatch.setenv("SPOT_FRAMEWORK_FRAME_CACHE_MB", "2.5")
    assert FrameCache().limit == int(2.5 * 2**20)
    monkeypatch.delenv("SPOT_FRAMEWORK_FRAME_CACHE_MB")
    assert FrameCache().limit == 2**30
    monkeypatch.setenv("SPOT_FRAMEWORK_FRAME_CACHE_MB", "lots")
    with pytest.raises(UsageError, match="SPOT_FRAMEWORK_FRAME_CACHE_MB='lots'"):
        FrameCache()
