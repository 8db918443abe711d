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

from spot_framework.scoring.mot import FramePairs, dense_pairs
from spot_framework.types import FloatArray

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

    def as_dict(self) -> dict[str, list[float]]:
        """The per-alpha counts, for a JSON file (:meth:`from_dict` reads them back)."""
        return {
            name: [float(v) for v in getattr(self, name)]
            for name in ("tp", "fn", "fp", "loc_sum", "assoc_sum")
        }

    @classmethod
    def from_dict(cls, counts: dict[str, list[float]]) -> HotaCounts:
        return cls(
            *(
                np.asarray(counts[name], np.float64)
                for name in ("tp", "fn", "fp", "loc_sum", "assoc_sum")
            )
        )

    def __add__(self, other: HotaCounts) -> HotaCounts:
        return HotaCounts(
            self.tp + other.tp,
            self.fn + other.fn,
            self.fp + other.fp,
            self.loc_sum + other.loc_sum,
            self.assoc_sum + other.assoc_sum,
        )


def hota_counts(frames: Sequence[FramePairs], n_gt: int, n_pred: int) -> HotaCounts:
    """HOTA counts of one sequence from its per-frame overlaps (IoU similarity).

    Only the pairs that overlap are ever stored: time and memory follow the boxes and
    their overlaps, not (ground-truth ids x predicted ids).
    """
    from scipy.optimize import linear_sum_assignment  # slow to import: on first use

    a = len(ALPHAS)
    tp, fn, fp, loc = np.zeros(a), np.zeros(a), np.zeros(a), np.zeros(a)
    gt_count = np.zeros(n_gt)
    pr_count = np.zeros(n_pred)
    for pairs in frames:
        gt_count[pairs.gt] += 1
        pr_count[pairs.pred] += 1
    overlapping = [p for p in frames if p.iou.size]
    if n_gt == 0 or n_pred == 0 or not overlapping:
        fn += gt_count.sum()
        fp += pr_count.sum()
        return HotaCounts(tp, fn, fp, loc, np.zeros(a))

    # 1. global alignment between ids, over the id pairs that ever overlap
    keys, normalised = [], []
    for pairs in overlapping:
        row_sum = np.bincount(pairs.rows, pairs.iou, minlength=len(pairs.gt))
        col_sum = np.bincount(pairs.cols, pairs.iou, minlength=len(pairs.pred))
        denominator = row_sum[pairs.rows] + col_sum[pairs.cols] - pairs.iou
        keys.append(pairs.gt[pairs.rows].astype(np.int64) * n_pred + pairs.pred[pairs.cols])
        normalised.append(pairs.iou / denominator)
    pair, pair_at = np.unique(np.concatenate(keys), return_inverse=True)
    potential = np.bincount(pair_at, np.concatenate(normalised), minlength=pair.size)
    pair_gt, pair_pred = pair // n_pred, pair % n_pred
    union = gt_count[pair_gt] + pr_count[pair_pred]
    alignment = potential / (union - potential)

    # 2. per-frame matching, counted at every alpha
    matches = np.zeros((a, pair.size))
    offsets = np.cumsum([0, *(p.iou.size for p in overlapping)])
    for pairs in frames:
        fn += len(pairs.gt)
        fp += len(pairs.pred)
    for pairs, start in zip(overlapping, offsets[:-1], strict=True):
        at = pair_at[start : start + pairs.iou.size]
        rows, cols, score, similarity, index = dense_pairs(
            pairs.rows, pairs.cols, alignment[at] * pairs.iou, pairs.iou, at.astype(float)
        )
        r, c = linear_sum_assignment(-score)
        matched = similarity[r, c]
        which = index[r, c].astype(np.int64)
        for k, alpha in enumerate(ALPHAS):
            ok = matched >= alpha - _EPS
            count = int(ok.sum())
            tp[k] += count
            fn[k] -= count
            fp[k] -= count
            if count:
                loc[k] += matched[ok].sum()
                matches[k, which[ok]] += 1

    # 3. association accuracy of each id pair, weighted by its TPs
    pair_iou = matches / np.maximum(1, union[None, :] - matches)
    assoc = (matches * pair_iou).sum(axis=1)
    return HotaCounts(tp, fn, fp, loc, assoc)


def combine(counts: Sequence[HotaCounts]) -> HotaCounts:
    """Sequences combined as TrackEval does: counts summed, AssA weighted by TPs."""
    total = counts[0]
    for item in counts[1:]:
        total = total + item
    return total
