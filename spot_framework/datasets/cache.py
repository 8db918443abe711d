"""Sequences whose frames are decoded (or rendered) once and replayed from memory.

Tuning runs one sequence through a method many times, one configuration (or one
batch) at a time. Reading the frames again every time is a large share of the cost:
rendering a 512 px synthetic frame takes 13-15 ms, against 20-35 ms for one Spot
configuration on it. :class:`FrameCache` keeps the frames of the sequences used
last within a byte budget (1 GiB per process; the environment variable
``SPOT_FRAMEWORK_FRAME_CACHE_MB`` sets it, 0 turns the cache off) and hands every
consumer copies, so that a stage writing into its input cannot change what the
next configuration sees.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterator
from typing import Any

from spot_framework.datasets.base import Sequence
from spot_framework.errors import UsageError
from spot_framework.types import Frame

DEFAULT_LIMIT_MB = 1024  # frames kept per process; SPOT_FRAMEWORK_FRAME_CACHE_MB overrides


def default_limit() -> int:
    """Bytes: ``SPOT_FRAMEWORK_FRAME_CACHE_MB`` (0 turns the cache off), else 1 GiB."""
    import os

    text = os.environ.get("SPOT_FRAMEWORK_FRAME_CACHE_MB", "").strip()
    if not text:
        return DEFAULT_LIMIT_MB << 20
    try:
        megabytes = float(text)
    except ValueError:
        raise UsageError(
            f"SPOT_FRAMEWORK_FRAME_CACHE_MB={text!r}: give a number of megabytes (0: off)"
        ) from None
    if not megabytes >= 0 or megabytes == float("inf"):  # nan fails every comparison
        raise UsageError(f"SPOT_FRAMEWORK_FRAME_CACHE_MB={text!r}: must be a number >= 0")
    return int(megabytes * (1 << 20))


class CachedSequence:
    """A sequence whose frames come from a :class:`FrameCache` after the first pass."""

    def __init__(self, sequence: Sequence, cache: FrameCache, key: Any) -> None:
        self._sequence = sequence
        self._cache = cache
        self._key = key

    def __getattr__(self, name: str) -> Any:
        return getattr(self._sequence, name)

    @property
    def name(self) -> str:
        return self._sequence.name

    @property
    def num_frames(self) -> int:
        return self._sequence.num_frames

    def frames(self) -> Iterator[Frame]:
        return self._cache.frames(self._key, self._sequence)


class FrameCache:
    """The frames of the sequences used last, up to ``limit`` bytes in all.

    A sequence larger than the limit is never stored: it is read on every pass.
    """

    def __init__(self, limit: int | None = None) -> None:
        self.limit = default_limit() if limit is None else limit
        self._frames: OrderedDict[Any, list[Frame]] = OrderedDict()
        self._too_large: set[Any] = set()
        self.passes = 0  # first passes over a sequence (decoded, not replayed)

    def wrap(self, sequence: Sequence, key: Any) -> CachedSequence:
        return CachedSequence(sequence, self, key)

    @property
    def nbytes(self) -> int:
        return sum(f.image.nbytes for frames in self._frames.values() for f in frames)

    def frames(self, key: Any, sequence: Sequence) -> Iterator[Frame]:
        stored = self._frames.get(key)
        if stored is not None:
            self._frames.move_to_end(key)
            for frame in stored:
                yield Frame(frame.index, frame.image.copy(), frame.timestamp)
            return
        self.passes += 1
        if key in self._too_large:
            yield from sequence.frames()
            return
        kept: list[Frame] | None = []
        size = 0
        for frame in sequence.frames():
            if kept is not None:
                size += frame.image.nbytes
                if size > self.limit:
                    kept = None
                    self._too_large.add(key)
                else:
                    kept.append(Frame(frame.index, frame.image.copy(), frame.timestamp))
            yield frame
        if kept is not None:  # a complete pass: keep it, dropping the oldest to fit
            self._frames[key] = kept
            while self.nbytes > self.limit and len(self._frames) > 1:
                self._frames.popitem(last=False)


def open_sequence(dataset: str, name: str) -> Sequence:
    """The sequence ``name`` of the dataset spec ``dataset``; a clear error if absent."""
    from spot_framework.datasets.opening import open_dataset

    opened = next((s for s in open_dataset(dataset).sequences() if s.name == name), None)
    if opened is None:
        raise UsageError(f"dataset {dataset!r} has no sequence {name!r}")
    return opened


class SequenceCache:
    """Sequences opened once by (dataset spec, name), their frames in a :class:`FrameCache`.

    For one run: a file changed on disk while it lives is not seen. Keep one per run
    (or per pool worker, which lives as long as its run), never across runs.
    """

    def __init__(self, frames: FrameCache | None = None, keep: int = 8) -> None:
        self.frames = frames or FrameCache()
        self.keep = keep
        self._opened: OrderedDict[tuple[str, str], CachedSequence] = OrderedDict()

    def get(self, dataset: str, name: str) -> CachedSequence:
        """The sequence ``name`` of ``dataset`` (opened at the first request)."""
        key = (dataset, name)
        sequence = self._opened.get(key)
        if sequence is None:
            sequence = self.frames.wrap(open_sequence(dataset, name), key)
            self._opened[key] = sequence
            while len(self._opened) > self.keep:
                self._opened.popitem(last=False)
        self._opened.move_to_end(key)
        return sequence


_PROCESS: list[SequenceCache] = []  # this process's, made at the first request


def sequence_for(dataset: str, name: str, *, reuse: bool) -> Any:
    """The sequence to run a job on: from this process's :class:`SequenceCache` when
    ``reuse`` (the process ends with the run, or :func:`forget_sequences` is called
    when it does), else opened afresh."""
    if not reuse:
        return open_sequence(dataset, name)
    if not _PROCESS:
        _PROCESS.append(SequenceCache())
    return _PROCESS[0].get(dataset, name)


def forget_sequences() -> None:
    """Drop this process's sequences and frames (the end of a run)."""
    _PROCESS.clear()
