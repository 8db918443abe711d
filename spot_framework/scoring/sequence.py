"""Score a sequence frame by frame, then combine sequences (one lifecycle for all metrics).

:class:`SequenceScorer` takes each frame's ground truth and predictions (boxes with
ids) and keeps what every metric needs: the detection counts of the chosen protocol,
a motmetrics accumulator (with our own ``1 - IoU`` distance matrices: motmetrics'
``iou_matrix`` fails on numpy 2) and the per-frame data for HOTA. :func:`combine`
merges finished sequences into dataset figures, both pooled and as per-sequence means.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from spot_framework.errors import UsageError
from spot_framework.geometry import iou_matrix
from spot_framework.scoring.detection import DetectionCounts, count_frame, parse_protocol
from spot_framework.scoring.hota import HotaCounts, hota_counts
from spot_framework.types import FloatArray, IntArray

MOT_METRICS = (
    "num_frames",
    "mota",
    "motp",
    "idf1",
    "idp",
    "idr",
    "num_switches",
    "num_fragmentations",
    "mostly_tracked",
    "partially_tracked",
    "mostly_lost",
    "num_false_positives",
    "num_misses",
    "num_objects",
    "recall",
    "precision",
)
SCORE_KEYS = (
    "tp",
    "fp",
    "fn",
    "precision",
    "recall",
    "f1",
    "mota",
    "motp",
    "idf1",
    "idp",
    "idr",
    "idsw",
    "mt",
    "pt",
    "ml",
    "frag",
    "hota",
    "deta",
    "assa",
)
"""The scores of a sequence, as ``spot-bench evaluate --json`` reports them."""
CELL_SCORES = tuple(k for k in SCORE_KEYS if k not in ("idp", "idr", "mt", "pt", "ml", "frag"))
"""The subset kept in a benchmark cell's row."""
RENAME = {
    "num_switches": "idsw",
    "num_fragmentations": "frag",
    "mostly_tracked": "mt",
    "partially_tracked": "pt",
    "mostly_lost": "ml",
    "num_false_positives": "mot_fp",
    "num_misses": "mot_fn",
    "num_objects": "gt_boxes",
    "recall": "mot_recall",
    "precision": "mot_precision",
}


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
        IoU at or above which a prediction may match a ground-truth box in the MOT
        metrics and HOTA's FP/FN are unaffected (HOTA sweeps its own thresholds).
    """

    protocol: str = "final"
    max_size: float | None = None
    mot_threshold: float = 1e-7
    counts: DetectionCounts = field(default_factory=DetectionCounts)
    frames: int = 0
    _gt_ids: list[IntArray] = field(default_factory=list, repr=False)
    _gt_boxes: list[FloatArray] = field(default_factory=list, repr=False)
    _pred_ids: list[IntArray] = field(default_factory=list, repr=False)
    _pred_boxes: list[FloatArray] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        self.protocol = parse_protocol(self.protocol)
        import motmetrics

        self._accumulator = motmetrics.MOTAccumulator(auto_id=True)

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
        distance = 1.0 - iou
        distance[iou < self.mot_threshold - 1e-12] = np.nan
        self._accumulator.update(
            list(np.asarray(gt_ids).tolist()), list(np.asarray(pred_ids).tolist()), distance
        )
        self._gt_ids.append(np.asarray(gt_ids, np.int64))
        self._gt_boxes.append(gt_xyxy)
        self._pred_ids.append(np.asarray(pred_ids, np.int64))
        self._pred_boxes.append(pred_xyxy)
        self.frames += 1
        return frame_counts

    def hota(self) -> HotaCounts:
        return hota_counts(self._gt_ids, self._gt_boxes, self._pred_ids, self._pred_boxes)

    def result(self) -> dict[str, Any]:
        """Every figure of the sequence: detection counts, MOT metrics, HOTA."""
        import motmetrics

        c = self.counts
        row: dict[str, Any] = {
            "frames": self.frames,
            "tp": c.tp,
            "fp": c.fp,
            "fn": c.fn,
            "precision": c.precision,
            "recall": c.recall,
            "f1": c.f1,
            "protocol": self.protocol,
        }
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pandas deprecations inside motmetrics
            summary = motmetrics.metrics.create().compute(
                self._accumulator, metrics=list(MOT_METRICS), name="sequence"
            )
        for metric in MOT_METRICS:
            value = summary[metric].iloc[0]
            value = float(value) if value is not None else math.nan
            row[RENAME.get(metric, metric)] = (
                int(value)
                if metric.startswith(("num_", "mostly", "partially")) and math.isfinite(value)
                else value
            )
        hota = self.hota()
        row.update(hota.summary())
        row["_hota"] = hota
        return row


def combine(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Dataset figures: pooled counts (and their P/R/F1), means of per-sequence P/R/F1
    (as Yin et al. report), and HOTA combined as TrackEval does."""
    if not rows:
        return {}
    pooled = DetectionCounts()
    for row in rows:
        pooled += DetectionCounts(row["tp"], row["fp"], row["fn"])
    out: dict[str, Any] = {
        "sequences": len(rows),
        "frames": sum(r["frames"] for r in rows),
        "tp": pooled.tp,
        "fp": pooled.fp,
        "fn": pooled.fn,
        "precision": pooled.precision,
        "recall": pooled.recall,
        "f1": pooled.f1,
        "mean_precision": float(np.mean([r["precision"] for r in rows])),
        "mean_recall": float(np.mean([r["recall"] for r in rows])),
        "mean_f1": float(np.mean([r["f1"] for r in rows])),
    }
    gt_boxes = sum(r.get("gt_boxes", 0) for r in rows)
    if gt_boxes:
        misses = sum(r["mot_fn"] for r in rows)
        false = sum(r["mot_fp"] for r in rows)
        switches = sum(r["idsw"] for r in rows)
        out["mota"] = 1.0 - (misses + false + switches) / gt_boxes
        out["idsw"] = switches
    hotas = [r["_hota"] for r in rows if "_hota" in r]
    if hotas:
        from spot_framework.scoring.hota import combine as combine_hota

        out.update(combine_hota(hotas).summary())
    return out
