"""Detection protocols: true positives, false positives and misses for one frame.

The thesis (Crutchfield 2023, Section 3.4.2.1) defines three objective functions:

``problem1``
    A detection that overlaps a ground-truth box at all (IoU > 0) is a true
    positive, once per ground-truth box it overlaps; a detection that overlaps
    nothing is a false positive; a ground-truth box that nothing overlaps is missed.
``problem2``
    As ``problem1``, but a detection wider or taller than ``max_size`` is a false
    positive whatever it overlaps.
``final`` (the default)
    As ``problem2``, and matching is one-to-one: pairs (IoU > 0) are taken in
    decreasing IoU, each detection and each ground-truth box used at most once
    (Section 3.4.2.1.3: "only allowed a single region with the largest IOU to be
    considered a true positive. All other regions are considered false positives").
    So a blob that merges two objects is one true positive, never two.

``iou:T`` and ``distance:D``
    The protocols of the later VISO detection papers (DSFNet, HiEUM): one-to-one
    Hungarian matching (``scipy.optimize.linear_sum_assignment``) of detections to
    ground-truth boxes, a pair allowed when its IoU is at least ``T`` or its centres
    are at most ``D`` px apart; no size limit.

Ties in ``final`` (pairs of equal IoU) go to the pair whose ground-truth box, then
detection, is first in ``(x1, y1, x2, y2)`` order, so the counts never depend on the
order in which boxes are listed. ``tp`` never exceeds the number of detections nor
the number of ground-truth boxes.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from spot_framework.errors import UsageError
from spot_framework.geometry import iou_matrix
from spot_framework.specs import split_protocol
from spot_framework.types import FloatArray

ProtocolName = str
PROTOCOLS: tuple[str, ...] = ("final", "problem1", "problem2", "iou:T", "distance:D")
_PARAMETRIC = re.compile(r"^(iou|distance):(\d+(\.\d*)?|\.\d+)$")


@dataclass(frozen=True)
class DetectionCounts:
    """Pooled true positives, false positives and misses."""

    tp: int = 0
    fp: int = 0
    fn: int = 0

    def __add__(self, other: DetectionCounts) -> DetectionCounts:
        return DetectionCounts(self.tp + other.tp, self.fp + other.fp, self.fn + other.fn)

    @property
    def precision(self) -> float:
        """``tp / (tp + fp)``; 0 when nothing was detected."""
        total = self.tp + self.fp
        return self.tp / total if total else 0.0

    @property
    def recall(self) -> float:
        """``tp / (tp + fn)``; 0 when there was nothing to find."""
        total = self.tp + self.fn
        return self.tp / total if total else 0.0

    @property
    def f1(self) -> float:
        """Harmonic mean of precision and recall."""
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r else 0.0


def parse_protocol(name: str) -> ProtocolName:
    """Check a protocol name: ``final``, ``problem1``, ``problem2``, ``iou:T``, ``distance:D``."""
    if name in ("final", "problem1", "problem2"):
        return name
    match = _PARAMETRIC.match(name)
    if match:
        value = float(match.group(2))
        if match.group(1) == "iou" and not 0 < value <= 1:
            raise UsageError(f"protocol {name!r}: the IoU threshold must be in (0, 1]")
        if match.group(1) == "distance" and value <= 0:
            raise UsageError(f"protocol {name!r}: the distance must be positive")
        return name
    raise UsageError(f"unknown scoring protocol {name!r}; choose one of {', '.join(PROTOCOLS)}")


def _hungarian(allowed: np.ndarray, cost: np.ndarray) -> int:
    """Size of the cheapest maximum one-to-one matching among allowed pairs."""
    if not allowed.any():
        return 0
    # imported here: scipy.optimize takes 0.25 s, which a command that only plans
    # cells for a process pool should not pay (the pool's workers preload it)
    from scipy.optimize import linear_sum_assignment

    big = cost[allowed].max() + 1.0 if allowed.any() else 1.0
    padded = np.where(allowed, cost, big * 1e6)
    rows, cols = linear_sum_assignment(padded)
    return int(allowed[rows, cols].sum())


def _pairs_allowed(
    truth: FloatArray, detections: FloatArray, protocol: ProtocolName
) -> tuple[np.ndarray, np.ndarray]:
    """Under ``iou:T`` or ``distance:D``: which (truth, detection) pairs may match, and
    the cost the Hungarian matching minimises (1 - IoU, or the centres' distance)."""
    kind, value = split_protocol(protocol)
    threshold = float(value)
    if kind == "iou":
        iou = iou_matrix(truth, detections)
        return iou >= threshold, 1.0 - iou
    centre_t = (truth[:, :2] + truth[:, 2:]) / 2
    centre_d = (detections[:, :2] + detections[:, 2:]) / 2
    cost = np.linalg.norm(centre_t[:, None] - centre_d[None], axis=2)
    return cost <= threshold, cost


def _canonical(boxes: FloatArray) -> FloatArray:
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    order = np.lexsort(boxes.T[::-1])
    return boxes[order]


def _greedy_one_to_one(iou: FloatArray) -> int:
    """Pairs (IoU > 0) taken in decreasing IoU, each row and column used once.

    Rows and columns are in canonical box order, and a tie goes to the lower row,
    then the lower column: the order of the pairs is total, so is the result.
    """
    return len(_greedy_pairs(iou))


def _greedy_pairs(iou: FloatArray) -> list[tuple[int, int]]:
    """The (row, column) pairs :func:`_greedy_one_to_one` counts."""
    rows, cols = np.nonzero(iou > 0)
    if rows.size == 0:
        return []
    order = np.lexsort((cols, rows, -iou[rows, cols]))
    row_used = np.zeros(iou.shape[0], bool)
    col_used = np.zeros(iou.shape[1], bool)
    pairs = []
    for row, col in zip(rows[order].tolist(), cols[order].tolist(), strict=True):
        if not row_used[row] and not col_used[col]:
            row_used[row] = col_used[col] = True
            pairs.append((row, col))
    return pairs


def count_frame(
    truth: FloatArray,
    detections: FloatArray,
    *,
    protocol: ProtocolName = "final",
    max_size: float | None = None,
) -> DetectionCounts:
    """Count one frame under a thesis protocol.

    Parameters
    ----------
    truth : ndarray, shape (G, 4)
        Ground-truth boxes, ``xyxy``.
    detections : ndarray, shape (D, 4)
        Detected boxes, ``xyxy``.
    protocol : {"final", "problem1", "problem2", "iou:T", "distance:D"}
    max_size : float, optional
        Largest allowed detection width or height (``problem2`` and ``final``).
    """
    truth = np.asarray(truth, dtype=np.float64).reshape(-1, 4)
    detections = _canonical(detections)
    if ":" in protocol:
        allowed, cost = _pairs_allowed(truth, detections, protocol)
        tp = _hungarian(allowed, cost) if len(truth) and len(detections) else 0
        return DetectionCounts(tp, len(detections) - tp, len(truth) - tp)
    oversized = np.zeros(len(detections), bool)
    if protocol != "problem1" and max_size is not None and len(detections):
        wh = detections[:, 2:] - detections[:, :2]
        oversized = np.any(wh > max_size, axis=1)
    valid = detections[~oversized]
    if protocol == "final":
        tp = _greedy_one_to_one(iou_matrix(_canonical(truth), valid))
        return DetectionCounts(tp, len(detections) - tp, len(truth) - tp)
    overlap = iou_matrix(truth, valid) > 0
    tp = int(overlap.sum())
    fp = int(oversized.sum()) + int((~overlap.any(axis=0)).sum())
    fn = int((~overlap.any(axis=1)).sum())
    return DetectionCounts(tp, fp, fn)


def frame_errors(
    truth: FloatArray,
    detections: FloatArray,
    *,
    protocol: ProtocolName = "final",
    max_size: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Which detections are false positives, and which ground-truth boxes are missed,
    under a protocol (bool arrays in the order the boxes are given): the boxes
    :func:`count_frame` counts as ``fp`` and ``fn``, for a recording to mark.

    Under ``iou:T`` and ``distance:D`` several maximum matchings may exist; this
    names one of them (the counts are the same for all).
    """
    truth = np.asarray(truth, dtype=np.float64).reshape(-1, 4)
    detections = np.asarray(detections, dtype=np.float64).reshape(-1, 4)
    found = np.zeros(len(truth), bool)
    kept = np.zeros(len(detections), bool)  # matched, or overlapping under problem1/2
    if ":" in protocol:
        allowed, cost = _pairs_allowed(truth, detections, protocol)
        if allowed.any():
            from scipy.optimize import linear_sum_assignment

            padded = np.where(allowed, cost, (cost[allowed].max() + 1.0) * 1e6)
            rows, cols = linear_sum_assignment(padded)
            good = allowed[rows, cols]
            found[rows[good]] = True
            kept[cols[good]] = True
        return ~kept, ~found
    oversized = np.zeros(len(detections), bool)
    if protocol != "problem1" and max_size is not None and len(detections):
        wh = detections[:, 2:] - detections[:, :2]
        oversized = np.any(wh > max_size, axis=1)
    valid = np.flatnonzero(~oversized)
    if protocol == "final":
        # the same canonical orders as count_frame, mapped back to the given order
        truth_order = np.lexsort(truth.T[::-1])
        boxes = detections[valid]
        valid_order = valid[np.lexsort(boxes.T[::-1])]
        iou = iou_matrix(truth[truth_order], detections[valid_order])
        for row, col in _greedy_pairs(iou):
            found[truth_order[row]] = True
            kept[valid_order[col]] = True
        return ~kept, ~found
    overlap = iou_matrix(truth, detections[valid]) > 0
    found[:] = overlap.any(axis=1)
    kept[valid] = overlap.any(axis=0)
    return ~kept, ~found
