"""The score family interface: what a family of scores is, and what its per-frame
state is given (the built-in families and the table of those in effect are in
:mod:`spot_framework.scoring.families`).

A :class:`ScoreFamily` says what it writes (its ``metrics``, the shown ones with their
name, direction, format and places, and its ``fields()``, every name it puts in a
sequence's row), how a sequence is scored (:meth:`ScoreFamily.start` gives a state
that is updated frame by frame and finished into the sequence's figures and the
counts a dataset's figures are combined from) and how sequences combine
(:meth:`ScoreFamily.combine`), in the shape of TrackEval's metric classes.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, ClassVar, Literal, Protocol

import numpy as np

from spot_framework.geometry import iou_matrix
from spot_framework.scoring.detection import DetectionCounts
from spot_framework.scoring.metrics import Metric
from spot_framework.types import FloatArray, IntArray

BUILTIN_FAMILY_NAMES = ("detection", "from-counts", "mot", "hota", "timing", "pixels")
"""The built-in families' names (a plugin's family takes another)."""

Level = Literal["boxes", "pixels", "cell"]
"""What a family scores: each frame's boxes against the boxes of the ground truth,
each frame's mask against pixel labels, or the cell as a whole (its timing)."""


@dataclass(frozen=True)
class SequenceSettings:
    """How a sequence is scored: the detection protocol, its size limit (already the
    sequence's own where none was given) and the IoU of a MOT match."""

    protocol: str = "final"
    max_size: float | None = None
    mot_threshold: float = 1e-7


@dataclass(frozen=True)
class BoxFrame:
    """One scored frame's boxes: the ground truth's and the method's tracks, with ids,
    and the frame's detection counts under the sequence's protocol. ``index`` is the
    frame's number in the sequence."""

    index: int
    gt_ids: IntArray
    gt_xyxy: FloatArray
    pred_ids: IntArray
    pred_xyxy: FloatArray
    counts: DetectionCounts

    @cached_property
    def iou(self) -> FloatArray:
        """The IoU of every ground-truth box (rows) with every predicted one."""
        return iou_matrix(self.gt_xyxy, self.pred_xyxy)


@dataclass(frozen=True)
class PixelFrame:
    """One scored frame's final mask against its pixel labels (CDnet's values)."""

    index: int
    mask: np.ndarray
    labels: np.ndarray
    roi: np.ndarray | None = None


@dataclass
class Finished:
    """A finished sequence's figures (a cell's row keeps those of the family's
    ``fields()``; ``spot-bench evaluate --json`` shows them all) and, under their own
    keys of the row's ``counts``, what its family combines with other sequences'."""

    figures: dict[str, Any]
    counts: dict[str, Any] = field(default_factory=dict)


class FamilyState(Protocol):
    """One sequence's state of a family: updated with each scored frame (a
    :class:`BoxFrame`, or a :class:`PixelFrame` for a pixel family), then finished.
    ``pairs`` is the sequence's ``SequencePairs`` (every frame's ids and overlapping
    pairs, :mod:`spot_framework.scoring.families`), for the track-level scores."""

    def update(self, frame: Any) -> None: ...

    def finish(self, pairs: Any) -> Finished: ...


class ScoreFamily(ABC):
    """A group of scores with one lifecycle: a sequence's state per frame, its
    summary, and how sequences combine into a dataset's figures.

    ``metrics`` are the family's entries in the metric table (what outputs show);
    ``fields()`` every name a cell's row carries, in its order (the metrics' names by
    default).
    ``from_counts``: a dataset's figures come from the counts the sequences kept
    (a row without them, written by an earlier version, leaves them ``None``), and
    are listed after the figures combined from the sequences' own values.
    """

    name: ClassVar[str]
    level: ClassVar[Level] = "boxes"
    metrics: ClassVar[tuple[Metric, ...]] = ()
    from_counts: ClassVar[bool] = True

    def fields(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.metrics)

    @abstractmethod
    def start(self, settings: SequenceSettings) -> FamilyState:
        """A fresh state for one sequence scored under ``settings``."""

    @abstractmethod
    def combine(self, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        """A dataset's figures from its sequences' rows (their figures and, under
        ``counts``, what each family kept); counts to keep go under ``counts``."""
