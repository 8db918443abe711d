"""``object_size=auto``: the objects' typical size found from the video itself.

A method's ``[scale]`` values follow the objects' size a dataset declares
(:mod:`spot_framework.scale`); most users do not know it in pixels. Where a dataset
spec gives no ``object_size`` and its kind declares none (``cdnet``, ``masks``,
``mot``, ``images``, ``video``), and everywhere with ``object_size=auto``, each
sequence's size is estimated without its ground truth, by a cheap first pass over its
first frames:

1. OpenCV's MOG2 (history 100, variance threshold 16, no shadows) on the grey frames;
2. from frame ``warm_up`` to frame ``frames``, its mask opened with a 3x3 square and
   cut into 8-connected blobs of at least ``min_area`` px;
3. the size is the *area-weighted* median of the blobs' sides (the side of a square of
   each box's area): the size most of the moving pixels belong to, not that of the
   specks of noise, which are many but small.

Fewer than ``min_blobs`` blobs (a video without movers, or too short) give no size:
the methods' values then stay as written, and :class:`ObjectSizeEstimateWarning` says
so. The estimate is made once a sequence (per process) and named in each row as
``estimated``. Its error on the real development set against each video's ground
truth is in ``benchmarks/results/accuracy.md`` (``benchmarks/check_object_size.py``).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from spot_framework.datasets.base import data_fingerprint
from spot_framework.datasets.proxy import DatasetProxy, Proxy

AUTO = "auto"
"""The ``object_size`` option's value that asks for an estimate."""

ESTIMATED = "estimated"
"""A row's ``scaled.source`` when the size was estimated."""


class ObjectSizeEstimateWarning(UserWarning):
    """``object_size=auto`` found no size (too few moving blobs)."""


@dataclass(frozen=True)
class SizeEstimate:
    """What the first pass found: the size (px, or None), and what it stood on."""

    size: float | None
    blobs: int
    frames: int


def blob_sides(mask: np.ndarray, min_area: int) -> tuple[np.ndarray, np.ndarray]:
    """The sides (sqrt of the box's area) and pixel areas of ``mask``'s 8-connected
    blobs of at least ``min_area`` px."""
    _, _, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    stats = stats[1:]
    keep = stats[:, cv2.CC_STAT_AREA] >= min_area
    boxes = stats[keep, cv2.CC_STAT_WIDTH].astype(float) * stats[keep, cv2.CC_STAT_HEIGHT]
    return np.sqrt(boxes), stats[keep, cv2.CC_STAT_AREA].astype(float)


def weighted_median(values: np.ndarray, weights: np.ndarray) -> float:
    """The smallest value at which the weights' running sum reaches half their total."""
    order = np.argsort(values, kind="stable")
    total = np.cumsum(weights[order])
    return float(values[order][int(np.searchsorted(total, total[-1] / 2))])


def estimate_size(
    images: Iterator[np.ndarray],
    *,
    frames: int = 150,
    warm_up: int = 20,
    min_area: int = 4,
    min_blobs: int = 20,
) -> SizeEstimate:
    """The objects' typical size from the first ``frames`` of ``images`` (see the
    module's docstring); no ground truth is read."""
    model = cv2.createBackgroundSubtractorMOG2(history=100, varThreshold=16, detectShadows=False)
    kernel = np.ones((3, 3), np.uint8)
    sides: list[np.ndarray] = []
    areas: list[np.ndarray] = []
    seen = 0
    for image in images:
        if seen >= frames:
            break
        grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
        if grey.dtype != np.uint8:
            grey = cv2.normalize(grey, None, 0, 255, cv2.NORM_MINMAX, cv2.CV_8U)
        mask = model.apply(grey)
        seen += 1
        if seen <= warm_up:
            continue
        opened = cv2.morphologyEx((mask > 0).astype(np.uint8), cv2.MORPH_OPEN, kernel)
        side, area = blob_sides(opened, min_area)
        sides.append(side)
        areas.append(area)
    found = np.concatenate(sides) if sides else np.zeros(0)
    if len(found) < min_blobs:
        return SizeEstimate(None, len(found), seen)
    return SizeEstimate(weighted_median(found, np.concatenate(areas)), len(found), seen)


_ESTIMATES: dict[tuple[str, str, str], SizeEstimate] = {}


class EstimatedSize(Proxy):
    """A sequence whose ``object_size`` is estimated from its frames when first read
    (every other attribute is the sequence's own); ``undeclared_only``: only where the
    sequence declares none (a kind's default stands)."""

    def __init__(self, sequence: Any, dataset: str, *, undeclared_only: bool = False) -> None:
        super().__init__(sequence)
        self._dataset = dataset
        self._undeclared_only = undeclared_only

    def key(self) -> Any:
        return (self._dataset, self._undeclared_only)

    @property
    def _declared(self) -> bool:
        return self._undeclared_only and getattr(self._inner, "object_size", None) is not None

    @property
    def size_estimate(self) -> SizeEstimate:
        found: SizeEstimate | None = self.__dict__.get("_found")
        if found is not None:
            return found
        key = (self._dataset, self._inner.name, data_fingerprint(self._inner))
        if key not in _ESTIMATES:
            _ESTIMATES[key] = estimate_size(frame.image for frame in self._inner.frames())
            if _ESTIMATES[key].size is None:
                warnings.warn(
                    f"{self._dataset}: sequence {self._inner.name!r}: estimating the "
                    f"objects' size found {_ESTIMATES[key].blobs} moving blobs in its first "
                    f"{_ESTIMATES[key].frames} frames, too few for a size; the methods' "
                    "values stay as written (give object_size=PX if you know it, or "
                    "object_size=0 for none)",
                    ObjectSizeEstimateWarning,
                    stacklevel=2,
                )
        self.__dict__["_found"] = _ESTIMATES[key]
        return _ESTIMATES[key]

    @property
    def object_size(self) -> float | None:
        if self._declared:
            return float(self._inner.object_size)
        return self.size_estimate.size

    @property
    def object_size_source(self) -> str | None:
        if self._declared:
            return getattr(self._inner, "object_size_source", None)
        return ESTIMATED if self.object_size is not None else None


class EstimatedSizeDataset(DatasetProxy):
    """A dataset whose sequences' sizes are estimated (``object_size=auto``)."""

    def __init__(self, dataset: Any, spec: str, *, undeclared_only: bool = False) -> None:
        super().__init__(dataset)
        self._spec = spec
        self._undeclared_only = undeclared_only

    def wrap(self, sequence: Any) -> EstimatedSize:
        return EstimatedSize(sequence, self._spec, undeclared_only=self._undeclared_only)
