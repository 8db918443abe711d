"""CLEAR MOT and identity metrics, as TrackEval defines and combines them.

Both follow TrackEval's reference code (``trackeval.metrics.CLEAR`` and ``Identity``)
step for step, on sparse per-frame overlaps, so that time and memory follow the boxes
and the pairs that overlap, never the square of the number of track ids:

CLEAR (Bernardin & Stiefelhagen 2008)
    Per frame, a Hungarian matching of ground truth to predictions that keeps a
    ground-truth object on the prediction it was matched to in the previous frame
    (a bonus of 1000) and otherwise maximises IoU; pairs below the threshold never
    match. ``MOTA = (TP - FP - IDSW) / (TP + FN)``, ``MOTP`` the mean IoU of the
    matches, MT / PT / ML the objects tracked for more than 80 %, at least 20 %, and
    less than 20 % of their frames, Frag the times a tracked object is taken up again.
Identity (Ristani et al. 2016)
    One global one-to-one assignment of ground-truth ids to predicted ids maximising
    the frames in which a pair overlaps at the threshold (IDTP); ``IDF1 = IDTP /
    (IDTP + (IDFP + IDFN) / 2)``. TrackEval solves it on a square cost matrix of
    (ground-truth ids + predicted ids); the same optimum is a maximum-weight matching
    of the pairs that ever overlap, solved here per connected component of that
    bipartite graph.

Sequences combine by summing counts (TrackEval's ``combine_sequences``). A figure
whose denominator is zero is undefined (``None``), not TrackEval's ``max(1, ...)``.

References
----------
Bernardin, K., Stiefelhagen, R. (2008). Evaluating Multiple Object Tracking
Performance: The CLEAR MOT Metrics. EURASIP JIVP.
Ristani, E., Solera, F., Zou, R., Cucchiara, R., Tomasi, C. (2016). Performance
Measures and a Data Set for Multi-Target, Multi-Camera Tracking. ECCV workshops.
Luiten, J., Hoffhues, A. (2020). TrackEval. https://github.com/JonathonLuiten/TrackEval
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from spot_framework.types import FloatArray, IntArray

_EPS = float(np.finfo(float).eps)


@dataclass(frozen=True)
class FramePairs:
    """One frame's ids and its overlapping pairs (IoU > 0), ids relabelled 0..n-1.

    ``rows`` and ``cols`` index ``gt`` and ``pred``; ``iou`` is their IoU.
    """

    gt: IntArray
    pred: IntArray
    rows: IntArray
    cols: IntArray
    iou: FloatArray


def _ratio(numerator: float, denominator: float) -> float | None:
    return numerator / denominator if denominator > 0 else None


@dataclass(frozen=True)
class ClearCounts:
    """CLEAR counts of one or more sequences; sequences combine by ``+``."""

    tp: int = 0
    fn: int = 0
    fp: int = 0
    idsw: int = 0
    mt: int = 0
    pt: int = 0
    ml: int = 0
    frag: int = 0
    motp_sum: float = 0.0  # IoU summed over the matches

    def __add__(self, other: ClearCounts) -> ClearCounts:
        return ClearCounts(*(getattr(self, f.name) + getattr(other, f.name) for f in fields(self)))

    def summary(self) -> dict[str, Any]:
        """Every CLEAR figure, under the names a cell row uses.

        ``motp`` is motmetrics' MOTP, the mean ``1 - IoU`` of the matches (lower is
        better); ``motp_iou`` is TrackEval's MOTP, their mean IoU (higher is better).
        """
        objects = self.tp + self.fn
        mean_iou = _ratio(self.motp_sum, self.tp)
        return {
            "mota": _ratio(self.tp - self.fp - self.idsw, objects),
            "motp": None if mean_iou is None else 1.0 - mean_iou,
            "motp_iou": mean_iou,
            "idsw": self.idsw,
            "frag": self.frag,
            "mt": self.mt,
            "pt": self.pt,
            "ml": self.ml,
            "mot_tp": self.tp,
            "mot_fp": self.fp,
            "mot_fn": self.fn,
            "gt_boxes": objects,
            "mot_recall": _ratio(self.tp, objects),
            "mot_precision": _ratio(self.tp, self.tp + self.fp),
        }


@dataclass(frozen=True)
class IdentityCounts:
    """IDTP, IDFP, IDFN of one or more sequences; sequences combine by ``+``."""

    idtp: int = 0
    idfp: int = 0
    idfn: int = 0

    def __add__(self, other: IdentityCounts) -> IdentityCounts:
        return IdentityCounts(
            self.idtp + other.idtp, self.idfp + other.idfp, self.idfn + other.idfn
        )

    def summary(self) -> dict[str, Any]:
        return {
            "idf1": _ratio(self.idtp, self.idtp + 0.5 * self.idfp + 0.5 * self.idfn),
            "idp": _ratio(self.idtp, self.idtp + self.idfp),
            "idr": _ratio(self.idtp, self.idtp + self.idfn),
            "idtp": self.idtp,
            "idfp": self.idfp,
            "idfn": self.idfn,
        }


def counts_as_dict(counts: ClearCounts | IdentityCounts) -> dict[str, Any]:
    return {k: (float(v) if isinstance(v, float) else int(v)) for k, v in asdict(counts).items()}


def dense_pairs(rows: IntArray, cols: IntArray, *values: FloatArray) -> tuple[Any, ...]:
    """Sparse pairs as dense matrices over just the rows and columns they touch:
    ``(row_index, col_index, matrix, ...)``, one matrix per array of values."""
    row_index, row_at = np.unique(rows, return_inverse=True)
    col_index, col_at = np.unique(cols, return_inverse=True)
    matrices = []
    for value in values:
        matrix = np.zeros((row_index.size, col_index.size))
        matrix[row_at, col_at] = value
        matrices.append(matrix)
    return (row_index, col_index, *matrices)


def clear_counts(frames: Sequence[FramePairs], n_gt: int, *, threshold: float) -> ClearCounts:
    """CLEAR counts of one sequence (TrackEval's ``CLEAR.eval_sequence``)."""
    from scipy.optimize import linear_sum_assignment  # slow to import: on first use

    tp = fn = fp = idsw = 0
    motp_sum = 0.0
    gt_count = np.zeros(n_gt)
    gt_matched = np.zeros(n_gt)
    gt_frag = np.zeros(n_gt)
    previous = np.full(n_gt, -1, np.int64)  # last tracker id each object had (IDSW)
    last_step = np.full(n_gt, -1, np.int64)  # its tracker id in the previous frame
    for pairs in frames:
        gt, pred = pairs.gt, pairs.pred
        if len(gt) == 0:
            fp += len(pred)
            continue
        gt_count[gt] += 1
        if len(pred) == 0:  # as TrackEval: the previous frame's matches are kept
            fn += len(gt)
            continue
        keep = pairs.iou >= threshold - _EPS
        rows = cols = np.zeros(0, np.int64)
        if keep.any():
            # keep each object on the prediction it had in the previous frame, then IoU
            continuing = pred[pairs.cols[keep]] == last_step[gt[pairs.rows[keep]]]
            row_index, col_index, score, iou = dense_pairs(
                pairs.rows[keep],
                pairs.cols[keep],
                1000.0 * continuing + pairs.iou[keep],
                pairs.iou[keep],
            )
            r, c = linear_sum_assignment(-score)
            matched = score[r, c] > _EPS
            r, c = r[matched], c[matched]
            rows, cols = row_index[r], col_index[c]
            motp_sum += float(iou[r, c].sum())
        matched_gt, matched_pred = gt[rows], pred[cols]
        earlier = previous[matched_gt]
        idsw += int(((earlier >= 0) & (earlier != matched_pred)).sum())
        gt_matched[matched_gt] += 1
        untracked_before = last_step < 0
        previous[matched_gt] = matched_pred
        last_step[:] = -1
        last_step[matched_gt] = matched_pred
        gt_frag += untracked_before & (last_step >= 0)
        tp += len(rows)
        fn += len(gt) - len(rows)
        fp += len(pred) - len(rows)
    seen = gt_count > 0
    ratio = gt_matched[seen] / gt_count[seen]
    mt = int((ratio > 0.8).sum())
    pt = int((ratio >= 0.2).sum()) - mt
    return ClearCounts(
        tp=tp,
        fn=fn,
        fp=fp,
        idsw=idsw,
        mt=mt,
        pt=pt,
        ml=n_gt - mt - pt,
        frag=int((gt_frag[gt_frag > 0] - 1).sum()),
        motp_sum=motp_sum,
    )


def identity_counts(
    frames: Sequence[FramePairs], n_gt: int, n_pred: int, *, threshold: float
) -> IdentityCounts:
    """IDTP, IDFP, IDFN of one sequence (TrackEval's ``Identity.eval_sequence``)."""
    from scipy.optimize import linear_sum_assignment
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    gt_boxes = sum(len(p.gt) for p in frames)
    pred_boxes = sum(len(p.pred) for p in frames)
    keys = [
        p.gt[p.rows[ok]].astype(np.int64) * n_pred + p.pred[p.cols[ok]]
        for p in frames
        if (ok := p.iou >= threshold).any()
    ]
    if not keys:
        return IdentityCounts(0, pred_boxes, gt_boxes)
    pair, overlaps = np.unique(np.concatenate(keys), return_counts=True)
    gt_of, pred_of = pair // n_pred, pair % n_pred
    # the ids that ever overlap, as one bipartite graph: gt nodes first, then predictions
    gt_nodes, gt_at = np.unique(gt_of, return_inverse=True)
    pred_nodes, pred_at = np.unique(pred_of, return_inverse=True)
    size = gt_nodes.size + pred_nodes.size
    graph = coo_matrix((np.ones(pair.size), (gt_at, gt_nodes.size + pred_at)), shape=(size, size))
    _, component = connected_components(graph, directed=False)
    idtp = 0
    order = np.argsort(component[gt_at], kind="stable")
    groups = np.split(order, np.flatnonzero(np.diff(component[gt_at][order])) + 1)
    for members in groups:  # one maximum-weight matching per component
        counts = overlaps[members].astype(np.float64)
        _, _, weight = dense_pairs(gt_at[members], pred_at[members], counts)
        r, c = linear_sum_assignment(weight, maximize=True)
        idtp += int(weight[r, c].sum())
    return IdentityCounts(idtp, pred_boxes - idtp, gt_boxes - idtp)
