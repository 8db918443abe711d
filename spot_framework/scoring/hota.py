"""HOTA: Higher Order Tracking Accuracy (Luiten et al. 2021), with DetA, AssA and LocA.

Implemented here, without TrackEval (which depends on ``opencv-python``), following
the paper and TrackEval's reference code step for step, and checked against
TrackEval's own numbers (``tests/data/hota/golden.json``).

For each localisation threshold ``alpha`` in 0.05, 0.10, ..., 0.95:

1. A global alignment score between every ground-truth id and tracker id,
   accumulated over all frames from per-frame "IoU-normalised" similarities.
2. Per frame, a Hungarian matching that maximises ``alignment * similarity``; pairs
   with similarity ``>= alpha`` are true positives (TP), the rest FN and FP.
3. ``DetA = TP / (TP + FN + FP)``; ``AssA`` = mean over TP of
   ``TPA / (TPA + FNA + FPA)`` for the TP's id pair; ``HOTA = sqrt(DetA AssA)``;
   ``LocA`` = mean similarity of the TPs.

The reported values are the means over the 19 thresholds.

References
----------
Luiten, J., Osep, A., Dendorfer, P., Torr, P., Geiger, A., Leal-Taixe, L., Leibe, B.
(2021). HOTA: A Higher Order Metric for Evaluating Multi-object Tracking. IJCV 129.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from spot_framework.geometry import iou_matrix
from spot_framework.types import FloatArray, IntArray

ALPHAS = np.arange(0.05, 0.99, 0.05)
_EPS = np.finfo(float).eps


@dataclass(frozen=True)
class HotaCounts:
    """Per-alpha counts of one or more sequences, combinable by addition of counts."""

    tp: FloatArray  # (A,)
    fn: FloatArray
    fp: FloatArray
    loc_sum: FloatArray  # sum of TP similarities
    assoc_sum: FloatArray  # sum over TPs of the id pair's association IoU

    @property
    def deta(self) -> FloatArray:
        return self.tp / np.maximum(1.0, self.tp + self.fn + self.fp)

    @property
    def assa(self) -> FloatArray:
        return self.assoc_sum / np.maximum(1.0, self.tp)

    @property
    def loca(self) -> FloatArray:
        return np.maximum(1e-10, self.loc_sum) / np.maximum(1e-10, self.tp)

    @property
    def hota_per_alpha(self) -> FloatArray:
        result: FloatArray = np.sqrt(self.deta * self.assa)
        return result

    def summary(self) -> dict[str, float]:
        """HOTA, DetA, AssA, LocA (means over alpha) and HOTA at the lowest alpha."""
        return {
            "hota": float(self.hota_per_alpha.mean()),
            "deta": float(self.deta.mean()),
            "assa": float(self.assa.mean()),
            "loca": float(self.loca.mean()),
            "hota0": float(self.hota_per_alpha[0]),
        }

    def __add__(self, other: HotaCounts) -> HotaCounts:
        return HotaCounts(
            self.tp + other.tp,
            self.fn + other.fn,
            self.fp + other.fp,
            self.loc_sum + other.loc_sum,
            self.assoc_sum + other.assoc_sum,
        )


def _relabel(ids: Sequence[IntArray]) -> tuple[list[IntArray], int]:
    every = np.concatenate([np.asarray(i, np.int64) for i in ids]) if ids else np.zeros(0, int)
    unique = np.unique(every)
    return [np.searchsorted(unique, np.asarray(i, np.int64)) for i in ids], int(unique.size)


def hota_counts(
    gt_ids: Sequence[IntArray],
    gt_boxes: Sequence[FloatArray],
    pred_ids: Sequence[IntArray],
    pred_boxes: Sequence[FloatArray],
) -> HotaCounts:
    """HOTA counts of one sequence from per-frame ids and ``xyxy`` boxes (IoU similarity)."""
    from scipy.optimize import linear_sum_assignment  # slow to import: on first use

    gts, n_gt = _relabel(gt_ids)
    prs, n_pr = _relabel(pred_ids)
    similarities = [iou_matrix(g, p) for g, p in zip(gt_boxes, pred_boxes, strict=True)]
    a = len(ALPHAS)
    tp, fn, fp, loc = np.zeros(a), np.zeros(a), np.zeros(a), np.zeros(a)
    if n_gt == 0 or n_pr == 0:
        fn += sum(len(g) for g in gts)
        fp += sum(len(p) for p in prs)
        return HotaCounts(tp, fn, fp, loc, np.zeros(a))

    # 1. global alignment between ids
    potential = np.zeros((n_gt, n_pr))
    gt_count = np.zeros((n_gt, 1))
    pr_count = np.zeros((1, n_pr))
    for g, p, sim in zip(gts, prs, similarities, strict=True):
        if len(g) and len(p):
            denominator = sim.sum(0)[None, :] + sim.sum(1)[:, None] - sim
            normalised = np.zeros_like(sim)
            ok = denominator > 0 + _EPS
            normalised[ok] = sim[ok] / denominator[ok]
            potential[g[:, None], p[None, :]] += normalised
        gt_count[g] += 1
        pr_count[0, p] += 1
    alignment = potential / (gt_count + pr_count - potential)

    # 2. per-frame matching, counted at every alpha
    matches = np.zeros((a, n_gt, n_pr))
    for g, p, sim in zip(gts, prs, similarities, strict=True):
        if len(g) == 0:
            fp += len(p)
            continue
        if len(p) == 0:
            fn += len(g)
            continue
        score = alignment[g[:, None], p[None, :]] * sim
        rows, cols = linear_sum_assignment(-score)
        matched = sim[rows, cols]
        for k, alpha in enumerate(ALPHAS):
            ok = matched >= alpha - _EPS
            count = int(ok.sum())
            tp[k] += count
            fn[k] += len(g) - count
            fp[k] += len(p) - count
            if count:
                loc[k] += matched[ok].sum()
                matches[k, g[rows[ok]], p[cols[ok]]] += 1

    # 3. association accuracy of each id pair, weighted by its TPs
    assoc = np.zeros(a)
    for k in range(a):
        count = matches[k]
        pair_iou = count / np.maximum(1, gt_count + pr_count - count)
        assoc[k] = float((count * pair_iou).sum())
    return HotaCounts(tp, fn, fp, loc, assoc)


def combine(counts: Sequence[HotaCounts]) -> HotaCounts:
    """Sequences combined as TrackEval does: counts summed, AssA weighted by TPs."""
    total = counts[0]
    for item in counts[1:]:
        total = total + item
    return total
