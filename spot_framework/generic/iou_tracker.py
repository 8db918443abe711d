"""``generic.iou``: a greedy IoU associator (Bochinski et al. 2017, IOU tracker)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import Field

from spot_framework.geometry import iou_matrix, iou_pairs, transform_boxes
from spot_framework.stages import StageConfig
from spot_framework.types import Detections, Motion, Tracks

DENSE_LIMIT = 40_000
"""Track x detection pairs up to which the whole IoU matrix is built; beyond it (a
noisy mask of thousands of regions) only the overlapping pairs are."""


class IouTrackerConfig(StageConfig):
    min_iou: float = Field(
        1e-6, gt=0, le=1, description="smallest IoU that links a detection to a track"
    )
    max_age: int = Field(
        1, ge=0, le=1000, description="frames a track may go unmatched before it ends"
    )
    min_hits: int = Field(1, ge=1, le=1000, description="matched frames before a track is reported")
    compensate: bool = Field(
        True, description="move track boxes by the camera motion before matching"
    )


def greedy_match(scores: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """One-to-one pairs of a score matrix, highest first, each ``>= threshold``.

    Ties are broken by row, then column, so the result does not depend on sort
    stability. Returns the matched row and column indices.
    """
    rows, cols = np.nonzero(scores >= threshold)
    return greedy_match_pairs(rows, cols, scores[rows, cols], threshold)


def greedy_match_pairs(
    rows: np.ndarray, cols: np.ndarray, scores: np.ndarray, threshold: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`greedy_match` of a sparse matrix given as its (row, column, score) entries
    (the absent ones below the threshold)."""
    keep = scores >= threshold
    rows, cols, scores = rows[keep], cols[keep], scores[keep]
    if rows.size == 0:
        return rows.astype(np.int64), cols.astype(np.int64)
    order = np.lexsort((cols, rows, -scores))
    used_rows: set[int] = set()
    used_cols: set[int] = set()
    keep_rows, keep_cols = [], []
    for r, c in zip(rows[order].tolist(), cols[order].tolist(), strict=True):
        if r not in used_rows and c not in used_cols:
            used_rows.add(r)
            used_cols.add(c)
            keep_rows.append(r)
            keep_cols.append(c)
    return np.array(keep_rows, dtype=np.int64), np.array(keep_cols, dtype=np.int64)


class IouTracker:
    """Link each detection to the track whose last box it overlaps most (greedy)."""

    name: ClassVar[str] = "generic.iou"
    kind: ClassVar[str] = "associator"
    Config: ClassVar[type[IouTrackerConfig]] = IouTrackerConfig

    def __init__(self, config: IouTrackerConfig | None = None) -> None:
        self.config = config or IouTrackerConfig()
        self.reset()

    def reset(self) -> None:
        self._boxes = np.zeros((0, 4))
        self._ids = np.zeros(0, dtype=np.int64)
        self._hits = np.zeros(0, dtype=np.int64)
        self._misses = np.zeros(0, dtype=np.int64)
        self._next_id = 1

    def associate(self, detections: Detections, motion: Motion) -> Tracks:
        c = self.config
        boxes = self._boxes
        if c.compensate and len(boxes) and len(motion):
            boxes = transform_boxes(motion.previous_to_current, boxes)
        if len(boxes) * len(detections) <= DENSE_LIMIT:
            rows, cols = greedy_match(iou_matrix(boxes, detections.xyxy), c.min_iou)
        else:  # the same pairs: min_iou > 0, and the pairs left out have IoU 0
            rows, cols = greedy_match_pairs(*iou_pairs(boxes, detections.xyxy), c.min_iou)

        matched = np.zeros(len(boxes), bool)
        matched[rows] = True
        boxes = boxes.copy()
        boxes[rows] = detections.xyxy[cols]
        hits = self._hits.copy()
        hits[rows] += 1
        misses = np.where(matched, 0, self._misses + 1)

        fresh = np.setdiff1d(np.arange(len(detections)), cols)
        new_ids = np.arange(self._next_id, self._next_id + fresh.size, dtype=np.int64)
        self._next_id += fresh.size

        alive = misses <= c.max_age
        self._boxes = np.concatenate([boxes[alive], detections.xyxy[fresh]])
        self._ids = np.concatenate([self._ids[alive], new_ids])
        self._hits = np.concatenate([hits[alive], np.ones(fresh.size, np.int64)])
        self._misses = np.concatenate([misses[alive], np.zeros(fresh.size, np.int64)])

        report = (self._misses == 0) & (self._hits >= c.min_hits)
        return Tracks(self._boxes[report], self._ids[report])
