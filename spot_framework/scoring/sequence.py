"""Score a sequence frame by frame, then combine sequences (one lifecycle for all metrics).

:class:`SequenceScorer` takes each frame's ground truth and predictions (boxes with
ids) and keeps what every metric needs: the detection counts of the chosen protocol,
and each frame's ids with its overlapping pairs only (sparse), from which CLEAR, the
identity metrics and HOTA are computed at the end. Memory follows the boxes and their
overlaps, never (ground-truth ids x predicted ids). :func:`combine` merges finished
sequences into dataset figures as TrackEval does: counts summed, then divided.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from spot_framework.errors import UsageError
from spot_framework.geometry import iou_matrix
from spot_framework.registry import metric_table
from spot_framework.scoring.detection import DetectionCounts, count_frame, parse_protocol
from spot_framework.scoring.hota import HotaCounts, hota_counts
from spot_framework.scoring.hota import combine as combine_hota
from spot_framework.scoring.mot import (
    ClearCounts,
    FramePairs,
    IdentityCounts,
    clear_counts,
    counts_as_dict,
    identity_counts,
)
from spot_framework.types import FloatArray, IntArray

SCORE_KEYS = (
    "tp",
    "fp",
    "fn",
    "precision",
    "recall",
    "f1",
    "mota",
    "motp",
    "motp_iou",
    "idf1",
    "idp",
    "idr",
    "idsw",
    "mt",
    "pt",
    "ml",
    "frag",
    "mot_fp",
    "mot_fn",
    "hota",
    "deta",
    "assa",
    "loca",
)
"""The built-in scores of a sequence or dataset, as ``spot-bench evaluate --json`` and
every cell of a run report them (``motp`` is the mean ``1 - IoU``: lower is better).
Plugins' metrics follow them (:func:`score_keys`)."""


def score_keys() -> tuple[str, ...]:
    """Every score of a sequence or dataset: the built-in ones, then the plugins'."""
    return (*SCORE_KEYS, *(m.name for m in metric_table().derived()))


def parse_mot_threshold(value: str | float) -> float:
    """``"any"`` (any overlap counts, TrackEval's 1e-7) or an IoU in (0, 1]."""
    if isinstance(value, str):
        if value == "any":
            return 1e-7
        try:
            value = float(value)
        except ValueError:
            raise UsageError(
                f"MOT threshold must be 'any' or an IoU in (0, 1], got {value!r}"
            ) from None
    if not 0 < value <= 1:
        raise UsageError(f"MOT threshold must be in (0, 1], got {value}")
    return float(value)


@dataclass
class SequenceScorer:
    """Accumulates one sequence's frames for every metric.

    Parameters
    ----------
    protocol
        Detection protocol: ``final``, ``problem1``, ``problem2``, ``iou:T``,
        ``distance:D``.
    max_size
        Largest allowed detection width or height (``problem2``, ``final``).
    mot_threshold
        IoU at or above which a prediction may match a ground-truth box in CLEAR and
        the identity metrics (HOTA sweeps its own thresholds).
    """

    protocol: str = "final"
    max_size: float | None = None
    mot_threshold: float = 1e-7
    counts: DetectionCounts = field(default_factory=DetectionCounts)
    frames: int = 0
    _gt_ids: list[IntArray] = field(default_factory=list, repr=False)
    _pred_ids: list[IntArray] = field(default_factory=list, repr=False)
    _pairs: list[tuple[IntArray, IntArray, FloatArray]] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        self.protocol = parse_protocol(self.protocol)

    def update(
        self, gt_ids: IntArray, gt_xyxy: FloatArray, pred_ids: IntArray, pred_xyxy: FloatArray
    ) -> DetectionCounts:
        """Add one frame; returns its detection counts."""
        gt_xyxy = np.asarray(gt_xyxy, np.float64).reshape(-1, 4)
        pred_xyxy = np.asarray(pred_xyxy, np.float64).reshape(-1, 4)
        frame_counts = count_frame(
            gt_xyxy, pred_xyxy, protocol=self.protocol, max_size=self.max_size
        )
        self.counts += frame_counts
        iou = iou_matrix(gt_xyxy, pred_xyxy)
        rows, cols = np.nonzero(iou > 0)
        self._pairs.append((rows.astype(np.int32), cols.astype(np.int32), iou[rows, cols]))
        self._gt_ids.append(np.asarray(gt_ids, np.int64).reshape(-1))
        self._pred_ids.append(np.asarray(pred_ids, np.int64).reshape(-1))
        self.frames += 1
        return frame_counts

    def skip_empty_frames(self, count: int) -> None:
        """Count ``count`` frames without ground truth or predictions (no metric moves)."""
        self.frames += count

    def _frame_pairs(self) -> tuple[list[FramePairs], int, int]:
        """Every frame's pairs with ids relabelled 0..n-1 over the sequence."""
        gt, n_gt = _relabel(self._gt_ids)
        pred, n_pred = _relabel(self._pred_ids)
        frames = [
            FramePairs(g, p, rows, cols, iou)
            for g, p, (rows, cols, iou) in zip(gt, pred, self._pairs, strict=True)
        ]
        return frames, n_gt, n_pred

    def result(self) -> dict[str, Any]:
        """Every figure of the sequence: detection counts, CLEAR, identity, HOTA, and
        under ``counts`` what :func:`combine` needs to merge it with others."""
        frames, n_gt, n_pred = self._frame_pairs()
        clear = clear_counts(frames, n_gt, threshold=self.mot_threshold)
        identity = identity_counts(frames, n_gt, n_pred, threshold=self.mot_threshold)
        hota = hota_counts(frames, n_gt, n_pred)
        row = {"frames": self.frames, **_detection_scores(self.counts)}
        row["protocol"] = self.protocol
        row |= clear.summary() | identity.summary() | hota.summary()
        row |= metric_table().from_counts(self.counts)  # plugins' metrics
        row["counts"] = {
            "clear": counts_as_dict(clear),
            "identity": counts_as_dict(identity),
            "hota": hota.as_dict(),
        }
        return row


def _relabel(ids: list[IntArray]) -> tuple[list[IntArray], int]:
    if not ids:
        return [], 0
    every = np.concatenate(ids)
    unique, inverse = np.unique(every, return_inverse=True)
    return np.split(inverse, np.cumsum([len(i) for i in ids])[:-1]), int(unique.size)


def _detection_scores(counts: DetectionCounts) -> dict[str, Any]:
    return {
        "tp": counts.tp,
        "fp": counts.fp,
        "fn": counts.fn,
        "precision": counts.precision,
        "recall": counts.recall,
        "f1": counts.f1,
    }


def _means(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The metrics a dataset makes as the mean of its sequences' values (CDnet's pixel
    measures), for those every row has; none when no row has one."""
    out: dict[str, Any] = {}
    for metric in metric_table():
        if metric.combine != "mean":
            continue
        values = [row.get(metric.name) for row in rows]
        known = [float(v) for v in values if v is not None]
        if known and len(known) == len(values):
            out[metric.name] = float(np.mean(known))
        elif known:
            out[metric.name] = None
    return out


def combine(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Dataset figures from finished sequences.

    The detection counts are pooled (and their P/R/F1 computed), beside the means of
    the per-sequence P/R/F1 (as Yin et al. report). CLEAR, identity and HOTA combine
    as TrackEval's COMBINED row: their counts are summed over the sequences, then
    divided (so MOTA, IDF1, MOTP and HOTA are not means of the sequences' values).
    Rows without ``counts`` (written by an earlier version) leave those ``None``.
    """
    if not rows:
        return {}
    pooled = DetectionCounts()
    for row in rows:
        pooled += DetectionCounts(row["tp"], row["fp"], row["fn"])
    out: dict[str, Any] = {
        "sequences": len(rows),
        "frames": sum(r["frames"] for r in rows),
        **_detection_scores(pooled),
        "mean_precision": float(np.mean([r["precision"] for r in rows])),
        "mean_recall": float(np.mean([r["recall"] for r in rows])),
        "mean_f1": float(np.mean([r["f1"] for r in rows])),
        **metric_table().from_counts(pooled),  # plugins' metrics, from the pooled counts
        **_means(rows),
    }
    if not all("counts" in r for r in rows):
        out.update(dict.fromkeys(k for k in score_keys() if k not in out))
        return out
    counts = [row["counts"] for row in rows]
    clear = sum((ClearCounts(**c["clear"]) for c in counts), ClearCounts())
    identity = sum((IdentityCounts(**c["identity"]) for c in counts), IdentityCounts())
    hota = combine_hota([HotaCounts.from_dict(c["hota"]) for c in counts])
    out |= clear.summary() | identity.summary() | hota.summary()
    out["counts"] = {
        "clear": counts_as_dict(clear),
        "identity": counts_as_dict(identity),
        "hota": hota.as_dict(),
    }
    return out
