"""Score a sequence frame by frame, then combine sequences (one lifecycle for every
score family).

:class:`SequenceScorer` hands each scored frame's ground truth and predictions (boxes
with ids) to the state of every box-level score family
(:mod:`spot_framework.scoring.families`), and keeps each frame's ids with its
overlapping pairs once (sparse) for the track-level families, which read them when the
sequence is finished. :func:`combine` merges finished sequences into dataset figures,
each family its own way (TrackEval's: counts summed, then divided).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from spot_framework.errors import UsageError
from spot_framework.scoring.detection import DetectionCounts, count_frame, parse_protocol
from spot_framework.scoring.families import (
    SCORE_KEYS,
    BoxFrame,
    FamilyState,
    FamilyTable,
    SequencePairs,
    SequenceSettings,
    score_families,
)
from spot_framework.types import FloatArray, IntArray

__all__ = ["SCORE_KEYS", "SequenceScorer", "combine", "parse_mot_threshold", "score_keys"]


def score_keys() -> tuple[str, ...]:
    """Every score of a sequence or dataset: the built-in ones, then the plugins'."""
    return score_families().score_keys()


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
    """Accumulates one sequence's frames for every box-level score family.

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
    families
        The families in effect (default: the installed plugins' and the built-in).
    """

    protocol: str = "final"
    max_size: float | None = None
    mot_threshold: float = 1e-7
    families: FamilyTable | None = None
    frames: int = 0
    _pairs: SequencePairs = field(default_factory=SequencePairs, repr=False)
    _states: list[FamilyState] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        self.protocol = parse_protocol(self.protocol)
        if self.families is None:
            self.families = score_families()
        settings = SequenceSettings(self.protocol, self.max_size, self.mot_threshold)
        self._states = [f.start(settings) for f in self.families.at("boxes")]

    def update(
        self,
        gt_ids: IntArray,
        gt_xyxy: FloatArray,
        pred_ids: IntArray,
        pred_xyxy: FloatArray,
        index: int | None = None,
    ) -> DetectionCounts:
        """Add one frame (``index``: its number in the sequence; default: the count of
        frames added before it); returns its detection counts."""
        gt_xyxy = np.asarray(gt_xyxy, np.float64).reshape(-1, 4)
        pred_xyxy = np.asarray(pred_xyxy, np.float64).reshape(-1, 4)
        frame_counts = count_frame(
            gt_xyxy, pred_xyxy, protocol=self.protocol, max_size=self.max_size
        )
        number = self.frames if index is None else index
        frame = BoxFrame(number, gt_ids, gt_xyxy, pred_ids, pred_xyxy, frame_counts)
        self._pairs.add(frame)
        for state in self._states:
            state.update(frame)
        self.frames += 1
        return frame_counts

    def skip_empty_frames(self, count: int) -> None:
        """Count ``count`` frames without ground truth or predictions (no metric moves)."""
        self.frames += count

    def result(self) -> dict[str, Any]:
        """Every figure of the sequence, each family's in the table's order, and under
        ``counts`` what :func:`combine` needs to merge it with others."""
        row: dict[str, Any] = {"frames": self.frames, "protocol": self.protocol}
        counts: dict[str, Any] = {}
        for state in self._states:
            finished = state.finish(self._pairs)
            row |= finished.figures
            counts |= finished.counts
        row["counts"] = counts
        return row


def combine(rows: list[dict[str, Any]], families: FamilyTable | None = None) -> dict[str, Any]:
    """Dataset figures from finished sequences, each family's from its sequences.

    First the figures combined from the sequences' own values: the detection counts
    pooled (and their P/R/F1 computed) beside the means of the per-sequence P/R/F1
    (as Yin et al. report), the plugins' metrics from the pooled counts, CDnet's pixel
    measures as means. Then those combined from the counts the sequences kept: CLEAR,
    identity and HOTA as TrackEval's COMBINED row (counts summed over the sequences,
    then divided, so MOTA, IDF1, MOTP and HOTA are not means of the sequences'
    values), then the plugins' families. Rows without ``counts`` (written by an earlier
    version) leave those ``None``.
    """
    if not rows:
        return {}
    table = families if families is not None else score_families()
    out: dict[str, Any] = {"sequences": len(rows), "frames": sum(r["frames"] for r in rows)}
    for family in table.families:
        if not family.from_counts and family.level != "cell":
            out |= family.combine(rows)
    if not all("counts" in r for r in rows):
        out.update(dict.fromkeys(k for k in table.score_keys() if k not in out))
        return out
    counts: dict[str, Any] = {}
    for family in table.families:
        if family.from_counts:
            figures = family.combine(rows)
            counts |= figures.pop("counts", {})
            out |= figures
    out["counts"] = counts
    return out
