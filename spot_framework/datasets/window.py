"""``window=N`` and ``lead=N``: each sequence cut to part of its frames.

Any dataset spec takes ``window=N`` (``cdnet:/data/devset:window=100``): every frame
before the first scored one is kept (a background model's warm-up, a CDnet video's
frames before its temporal ROI) and the sequence ends after ``N`` scored frames, its
ground truth and pixel labels with it. It is how a study tunes slow methods on a
stated part of each video (``spot-bench study --tune-window N``) and how a user takes a
quick look at a long one; the cell is another cell (the spec differs), never mixed
with the whole video's. ``lead=N`` keeps only the ``N`` frames before the first scored
one (a CDnet video's 470 to 1,000 frames before its temporal ROI cut to a model's
warm-up), with or without a window.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from spot_framework.datasets.base import GroundTruth
from spot_framework.datasets.proxy import DatasetProxy, Proxy
from spot_framework.errors import UsageError


def parse_window(spec: str, text: str, *, key: str = "window", least: int = 1) -> int:
    """``window``'s (or ``lead``'s) value: a whole number of frames, ``least`` or more
    (a usage error naming the spec otherwise)."""
    try:
        count = int(text)
    except ValueError:
        count = least - 1
    if count < least or str(count) != text.strip():
        raise UsageError(
            f"dataset spec {spec!r}: {key}={text!r} is not a number of frames >= {least}"
        )
    return count


class Windowed(Proxy):
    """A sequence cut after its first ``count`` scored frames (None: not cut), and
    starting ``lead`` frames before the first scored one (None: from its first frame);
    every other attribute is the sequence's own."""

    def __init__(self, sequence: Any, count: int | None, lead: int | None = None) -> None:
        super().__init__(sequence)
        scored: range | None = getattr(sequence, "scored_frames", None)
        start = scored.start if scored is not None else 0
        stop = scored.stop if scored is not None else sequence.num_frames
        self._end: int = int(sequence.num_frames)
        if count is not None:
            self._end = min(start + count, stop, self._end)
        self._first = 0 if lead is None else max(0, start - lead)
        self._scored = None if scored is None else range(start, min(stop, self._end))
        self._count, self._lead = count, lead

    def key(self) -> Any:
        return (self._first, self._end)

    @property
    def num_frames(self) -> int:
        return self._end

    @property
    def scored_frames(self) -> range | None:
        if self._scored is None:
            raise AttributeError("scored_frames")
        return self._scored

    @property
    def scored_why(self) -> str:
        """Which frames are scored and why (``dataset stats``' ``scored`` column)."""
        own = getattr(self._inner, "scored_why", None)
        cuts = []
        if self._count is not None:
            start = self._scored.start if self._scored else 0
            cuts.append(f"window: {self._end - start} scored frames")
        if self._lead is not None:
            cuts.append(f"lead: from frame {self._first}")
        return "; ".join([own, *cuts] if own else cuts)

    @property
    def ground_truth(self) -> GroundTruth | None:
        truth: GroundTruth | None = self._inner.ground_truth
        if truth is None:
            return None
        keep = truth.frames < self._end
        return GroundTruth(truth.frames[keep], truth.ids[keep], truth.xyxy[keep], self._end)

    def frames(self) -> Iterator[Any]:
        for frame in self._inner.frames():
            if frame.index >= self._end:
                return
            if frame.index >= self._first:
                yield frame


class WindowedDataset(DatasetProxy):
    """A dataset whose sequences are cut after their first ``count`` scored frames."""

    def __init__(self, dataset: Any, count: int | None, lead: int | None = None) -> None:
        super().__init__(dataset)
        self._count, self._lead = count, lead

    def wrap(self, sequence: Any) -> Windowed:
        return Windowed(sequence, self._count, self._lead)
