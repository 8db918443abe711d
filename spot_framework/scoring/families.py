"""The built-in score families, and the table of the families in effect.

Each family is one class with one interface (:mod:`spot_framework.scoring.family`):

- :class:`DetectionFamily`: the thesis's protocols' TP, FP, FN and their precision,
  recall and F1 (the final objective function);
- :class:`CountsFamily`: the metrics plugins compute from the detection counts
  (``Metric.from_counts``);
- :class:`MotFamily`: CLEAR MOT and the identity scores (TrackEval's CLEAR and
  Identity);
- :class:`HotaFamily`: HOTA, DetA, AssA, LocA;
- :class:`PixelFamily`: CDnet 2014's pixel-level measures of the final mask;
- :class:`TimingFamily`: a cell's seconds and frames per second (written by the
  runner, not by a scorer).

A plugin adds a family with per-frame state of its own through
``spot_register_metrics`` (``registry.add_family``): its scores then appear in
results.csv and results.json, the command line's table, the reports, as tune
objectives and in a study's rows, as its metrics' ``show`` says. :func:`score_families`
is the table in effect, :func:`metric_table` its metrics.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from spot_framework.scoring.detection import DetectionCounts
from spot_framework.scoring.family import (
    BoxFrame,
    FamilyState,
    Finished,
    Level,
    PixelFrame,
    ScoreFamily,
    SequenceSettings,
)
from spot_framework.scoring.hota import HotaCounts, hota_counts
from spot_framework.scoring.hota import combine as combine_hota
from spot_framework.scoring.metrics import BUILTIN, Metric, MetricTable
from spot_framework.scoring.mot import (
    ClearCounts,
    FramePairs,
    IdentityCounts,
    clear_counts,
    counts_as_dict,
    identity_counts,
)
from spot_framework.scoring.pixels import PixelCounts, count_pixels
from spot_framework.types import FloatArray, IntArray

if TYPE_CHECKING:
    from spot_framework.registry import Catalogue

__all__ = [
    "BoxFrame", "CountsFamily", "DetectionFamily", "FamilyState", "FamilyTable", "Finished",
    "HotaFamily", "MotFamily", "PixelFamily", "PixelFrame", "SCORE_KEYS", "ScoreFamily",
    "SequencePairs", "SequenceSettings", "TimingFamily", "metric_table", "score_families",
]  # fmt: skip


def _builtin(*names: str) -> tuple[Metric, ...]:
    """The built-in metric table's entries of these names (their labels and places)."""
    by_name = {m.name: m for m in BUILTIN}
    return tuple(by_name[name] for name in names)


class SequencePairs:
    """Every frame's ids and overlapping pairs (sparse), ids relabelled 0..n-1 over
    the sequence: what the track-level families read when a sequence is finished.
    Memory follows the boxes and their overlaps, never (ground-truth ids x predicted
    ids)."""

    def __init__(self) -> None:
        self._gt_ids: list[IntArray] = []
        self._pred_ids: list[IntArray] = []
        self._pairs: list[tuple[IntArray, IntArray, FloatArray]] = []
        self._relabelled: tuple[list[FramePairs], int, int] | None = None

    def add(self, frame: BoxFrame) -> None:
        iou = frame.iou
        rows, cols = np.nonzero(iou > 0)
        self._pairs.append((rows.astype(np.int32), cols.astype(np.int32), iou[rows, cols]))
        self._gt_ids.append(np.asarray(frame.gt_ids, np.int64).reshape(-1))
        self._pred_ids.append(np.asarray(frame.pred_ids, np.int64).reshape(-1))
        self._relabelled = None

    def relabelled(self) -> tuple[list[FramePairs], int, int]:
        """Each frame's pairs with ids 0..n-1, and the numbers of ground-truth and
        predicted ids."""
        if self._relabelled is None:
            gt, n_gt = _relabel(self._gt_ids)
            pred, n_pred = _relabel(self._pred_ids)
            frames = [
                FramePairs(g, p, rows, cols, iou)
                for g, p, (rows, cols, iou) in zip(gt, pred, self._pairs, strict=True)
            ]
            self._relabelled = (frames, n_gt, n_pred)
        return self._relabelled


def _relabel(ids: list[IntArray]) -> tuple[list[IntArray], int]:
    if not ids:
        return [], 0
    every = np.concatenate(ids)
    unique, inverse = np.unique(every, return_inverse=True)
    return np.split(inverse, np.cumsum([len(i) for i in ids])[:-1]), int(unique.size)


class _DetectionState:
    def __init__(self) -> None:
        self.counts = DetectionCounts()

    def update(self, frame: BoxFrame) -> None:
        self.counts += frame.counts

    def finish(self, pairs: SequencePairs) -> Finished:
        return Finished(detection_scores(self.counts))


def detection_scores(counts: DetectionCounts) -> dict[str, Any]:
    """TP, FP, FN, precision, recall, F1 of ``counts``."""
    return {
        "tp": counts.tp,
        "fp": counts.fp,
        "fn": counts.fn,
        "precision": counts.precision,
        "recall": counts.recall,
        "f1": counts.f1,
    }


def _pooled(rows: Sequence[Mapping[str, Any]]) -> DetectionCounts:
    pooled = DetectionCounts()
    for row in rows:
        pooled += DetectionCounts(row["tp"], row["fp"], row["fn"])
    return pooled


class DetectionFamily(ScoreFamily):
    """The thesis's detection counts under the chosen protocol and their precision,
    recall and F1; a dataset pools the counts, and keeps the means of the sequences'
    precision, recall and F1 beside them (as Yin et al. report)."""

    name = "detection"
    from_counts = False
    metrics = _builtin("precision", "recall", "f1", "mean_f1", "tp", "fp", "fn")

    def fields(self) -> tuple[str, ...]:
        return ("precision", "recall", "f1", "tp", "fp", "fn")

    def start(self, settings: SequenceSettings) -> _DetectionState:
        return _DetectionState()

    def combine(self, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        return {
            **detection_scores(_pooled(rows)),
            "mean_precision": float(np.mean([r["precision"] for r in rows])),
            "mean_recall": float(np.mean([r["recall"] for r in rows])),
            "mean_f1": float(np.mean([r["f1"] for r in rows])),
        }


class _CountsState(_DetectionState):
    def __init__(self, family: CountsFamily) -> None:
        super().__init__()
        self.family = family

    def finish(self, pairs: SequencePairs) -> Finished:
        return Finished(self.family.values(self.counts))


class CountsFamily(ScoreFamily):
    """The plugins' metrics computed from the detection counts (``from_counts``): of a
    sequence from its counts, of a dataset from the pooled counts (and of every
    sample of a tune, from its counts)."""

    name = "from-counts"
    from_counts = False

    def __init__(self, metrics: Sequence[Metric]) -> None:
        self.derived = tuple(metrics)

    def fields(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.derived)

    def values(self, counts: DetectionCounts) -> dict[str, Any]:
        out = {}
        for metric in self.derived:
            assert metric.from_counts is not None
            value = metric.from_counts(counts)
            out[metric.name] = float(value) if isinstance(value, float) else value
        return out

    def start(self, settings: SequenceSettings) -> _CountsState:
        return _CountsState(self)

    def combine(self, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        return self.values(_pooled(rows))


class _TrackState:
    """The track-level families read the sequence's pairs when it is finished."""

    def __init__(self, family: MotFamily | HotaFamily, settings: SequenceSettings) -> None:
        self.family = family
        self.settings = settings

    def update(self, frame: BoxFrame) -> None:
        pass  # the scorer keeps every frame's pairs once for all of them

    def finish(self, pairs: SequencePairs) -> Finished:
        return self.family.finish(pairs, self.settings)


class MotFamily(ScoreFamily):
    """CLEAR MOT and the identity scores, as TrackEval's CLEAR and Identity: a dataset
    sums the counts of its sequences, then divides (its MOTA and IDF1 are not means
    of the sequences')."""

    name = "mot"
    metrics = _builtin("mota", "motp", "motp_iou", "idf1", "idsw")

    def fields(self) -> tuple[str, ...]:
        return (
            "mota", "motp", "motp_iou", "idf1", "idp", "idr", "idsw", "mt", "pt", "ml",
            "frag", "mot_fp", "mot_fn",
        )  # fmt: skip

    def start(self, settings: SequenceSettings) -> _TrackState:
        return _TrackState(self, settings)

    def finish(self, pairs: SequencePairs, settings: SequenceSettings) -> Finished:
        frames, n_gt, n_pred = pairs.relabelled()
        clear = clear_counts(frames, n_gt, threshold=settings.mot_threshold)
        identity = identity_counts(frames, n_gt, n_pred, threshold=settings.mot_threshold)
        summary = clear.summary() | identity.summary()
        counts = {"clear": counts_as_dict(clear), "identity": counts_as_dict(identity)}
        return Finished(summary, counts)

    def combine(self, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        counts = [row["counts"] for row in rows]
        clear = sum((ClearCounts(**c["clear"]) for c in counts), ClearCounts())
        identity = sum((IdentityCounts(**c["identity"]) for c in counts), IdentityCounts())
        return {
            **clear.summary(),
            **identity.summary(),
            "counts": {"clear": counts_as_dict(clear), "identity": counts_as_dict(identity)},
        }


class HotaFamily(ScoreFamily):
    """HOTA (Luiten et al. 2021), with DetA, AssA and LocA: means over the alpha
    thresholds of per-alpha counts, which a dataset sums over its sequences."""

    name = "hota"
    metrics = _builtin("hota")

    def fields(self) -> tuple[str, ...]:
        return ("hota", "deta", "assa", "loca")

    def start(self, settings: SequenceSettings) -> _TrackState:
        return _TrackState(self, settings)

    def finish(self, pairs: SequencePairs, settings: SequenceSettings) -> Finished:
        frames, n_gt, n_pred = pairs.relabelled()
        hota = hota_counts(frames, n_gt, n_pred)
        return Finished(hota.summary(), {"hota": hota.as_dict()})

    def combine(self, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        hota = combine_hota([HotaCounts.from_dict(row["counts"]["hota"]) for row in rows])
        return {**hota.summary(), "counts": {"hota": hota.as_dict()}}


PIXEL_METRICS = {
    "pixel_f": "f_measure",
    "pixel_precision": "precision",
    "pixel_recall": "re",
    "pixel_specificity": "sp",
    "pixel_fpr": "fpr",
    "pixel_fnr": "fnr",
    "pixel_pwc": "pwc",
}
"""The metric table's names of CDnet's figures (:mod:`spot_framework.scoring.pixels`)."""


class _PixelState:
    def __init__(self) -> None:
        self.counts = PixelCounts()

    def update(self, frame: PixelFrame) -> None:
        self.counts += count_pixels(frame.mask, frame.labels, frame.roi)

    def finish(self, pairs: SequencePairs) -> Finished:
        figures = self.counts.figures()
        return Finished(
            {name: figures[key] for name, key in PIXEL_METRICS.items()},
            {"pixels": self.counts.as_dict()},
        )


class PixelFamily(ScoreFamily):
    """CDnet 2014's pixel-level measures: each scored frame's final mask against the
    pixel labels inside the region of interest (:mod:`spot_framework.scoring.pixels`);
    a dataset's figure is the mean of its videos', as CDnet makes a category's."""

    name = "pixels"
    level = "pixels"
    from_counts = False
    metrics = _builtin(
        "pixel_f",
        "pixel_precision",
        "pixel_recall",
        "pixel_specificity",
        "pixel_fpr",
        "pixel_fnr",
        "pixel_pwc",
    )

    def start(self, settings: SequenceSettings) -> _PixelState:
        return _PixelState()

    def combine(self, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        """The mean of the sequences' values, for the figures every row has; none when
        only some have one (a figure no row has is left out)."""
        out: dict[str, Any] = {}
        for name in self.fields():
            values = [row.get(name) for row in rows]
            known = [float(v) for v in values if v is not None]
            if known and len(known) == len(values):
                out[name] = float(np.mean(known))
            elif known:
                out[name] = None
        return out


class TimingFamily(ScoreFamily):
    """A cell's cost: its wall-clock seconds and its stages' frames per second. The
    runner measures them (they are the cell's, not a scorer's); a dataset's figures
    are the summed seconds and the frames over the stages' busy seconds
    (``results.aggregate`` combines the finished cells with :meth:`combine`, and
    refuses to pool frames per second measured under different conditions)."""

    name = "timing"
    level = "cell"
    from_counts = False
    metrics = _builtin("seconds", "fps")

    def fields(self) -> tuple[str, ...]:
        return ()  # not a score of the row's: the cell's own seconds and fps

    def start(self, settings: SequenceSettings) -> FamilyState:
        raise TypeError(
            "the timing family has no per-frame state: a cell's seconds and fps are the "
            "runner's (a family at level 'cell' is never started)"
        )

    def combine(self, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        busy = sum(r["frames"] / r["fps"] for r in rows if r.get("fps"))
        frames = sum(r["frames"] for r in rows)
        return {"seconds": sum(r["seconds"] for r in rows), "fps": frames / busy if busy else None}


BUILTIN_FAMILIES: tuple[ScoreFamily, ...] = (
    DetectionFamily(),
    MotFamily(),
    HotaFamily(),
    TimingFamily(),
    PixelFamily(),
)
"""The built-in families, in the order of the metric table (results.csv's columns)."""

ROW_FAMILIES = ("detection", "mot", "hota")
"""The families every scored sequence's row has (its ``SCORE_KEYS``)."""


class FamilyTable:
    """The families in effect: the built-in ones, the plugins' metrics from counts,
    then the plugins' families; and the metric table they make."""

    def __init__(
        self, families: Sequence[ScoreFamily] = (), derived: Sequence[Metric] = ()
    ) -> None:
        builtin = {f.name: f for f in BUILTIN_FAMILIES}
        self.derived = CountsFamily(derived)
        plugins = [f for f in families if f.name not in builtin]
        # a sequence row's order: detection, tracking, HOTA, the plugins', the pixels'
        self.families: list[ScoreFamily] = [
            builtin["detection"], builtin["mot"], builtin["hota"], self.derived,
            *plugins, builtin["timing"], builtin["pixels"],
        ]  # fmt: skip
        added = [metric for family in plugins for metric in family.metrics]
        self.metrics = MetricTable([*BUILTIN, *added, *derived], stateful=_stateful(plugins))

    def at(self, level: Level) -> list[ScoreFamily]:
        return [f for f in self.families if f.level == level]

    def score_keys(self) -> tuple[str, ...]:
        """Every score of a sequence row: the built-in ones, then the plugins'."""
        names: list[str] = []
        for family in self.at("boxes"):
            names.extend(family.fields())
        return tuple(names)

    def plugins(self) -> list[ScoreFamily]:
        builtin = {f.name for f in BUILTIN_FAMILIES}
        return [f for f in self.families if f.name not in builtin and f is not self.derived]


def _stateful(families: Sequence[ScoreFamily]) -> set[str]:
    return {m.name for f in families for m in f.metrics}


SCORE_KEYS = tuple(name for f in BUILTIN_FAMILIES if f.name in ROW_FAMILIES for name in f.fields())
"""The built-in scores of a sequence's row, in its order (``motp`` is the mean
``1 - IoU``: lower is better)."""


def family_table(catalogue: Catalogue | None = None) -> FamilyTable:
    """The score families of ``catalogue`` (default: the installed plugins'): the
    built-in ones, the plugins' metrics computed from the detection counts, then the
    plugins' families (``spot_register_metrics``)."""
    from spot_framework.registry import get_catalogue

    entries = (catalogue or get_catalogue()).metric_entries.values()
    families: dict[str, ScoreFamily] = {}
    derived = []
    for entry in entries:
        if entry.family is None:
            derived.append(entry.metric)
        else:
            families.setdefault(entry.family.name, entry.family)
    return FamilyTable(list(families.values()), derived)


def score_families() -> FamilyTable:
    """The score families in effect (the installed plugins' and the built-in)."""
    return family_table()


def metric_table() -> MetricTable:
    """The metrics in effect: the built-in ones and those the installed plugins
    registered (``spot_register_metrics``)."""
    return family_table().metrics
