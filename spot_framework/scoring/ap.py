"""Precision-recall fronts, AP and mAP (thesis Section 3.4, Chapter 5).

The thesis scores a method on a video by the configurations its design-space
exploration tried: each gives one (precision, recall) point; AP is the area under
the precision-recall curve traced by the Pareto front of those points.

Interpolation (see ``docs/evaluation.md`` for a worked example): the Pareto front is
sorted by increasing recall ``r_1 < ... < r_n`` (precision then decreases,
``p_1 > ... > p_n``). The curve is the step function that holds precision ``p_i`` on
``(r_{i-1}, r_i]``, with ``r_0 = 0``: the interpolated precision at recall ``r`` is
the best precision reached at recall ``r`` or more, as in PASCAL VOC's all-point AP.
Beyond ``r_n`` precision is 0. So ``AP = sum_i (r_i - r_{i-1}) p_i``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from spot_framework.types import FloatArray


def pareto_front(points: Sequence[Sequence[float]] | FloatArray) -> FloatArray:
    """The points that no other point beats on both coordinates (both maximised).

    Returns the front as an (K, 2) array of (precision, recall), sorted by recall.
    Duplicates are kept once; a point equal on one coordinate and worse on the other
    is dominated.
    """
    array = np.unique(np.asarray(points, dtype=np.float64).reshape(-1, 2), axis=0)
    if array.shape[0] == 0:
        return array
    # sort by recall descending, then precision descending; sweep keeping new best precision
    order = np.lexsort((-array[:, 0], -array[:, 1]))
    best = -np.inf
    keep = []
    for index in order:
        precision = array[index, 0]
        if precision > best:
            keep.append(index)
            best = precision
    front = array[keep]
    result: FloatArray = front[np.argsort(front[:, 1], kind="stable")]
    return result


def average_precision(points: Sequence[Sequence[float]] | FloatArray) -> float:
    """Area under the step curve of the Pareto front of (precision, recall) points."""
    front = pareto_front(points)
    if front.shape[0] == 0:
        return 0.0
    recall = np.concatenate([[0.0], front[:, 1]])
    return float(np.sum(np.diff(recall) * front[:, 0]))


def mean_average_precision(per_sequence: Sequence[Sequence[Sequence[float]]]) -> float:
    """mAP: the mean of the per-sequence APs."""
    if not per_sequence:
        return 0.0
    return float(np.mean([average_precision(points) for points in per_sequence]))
