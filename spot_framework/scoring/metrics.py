"""The metric table: every score a run, a report, a tune or a study shows, in one place.

Each :class:`Metric` says what it is called, which way is better, how it is printed,
how a dataset's figure is made from its sequences', and where it is shown: the
columns of ``results.csv``, the command line's summary table, the report's tables,
``spot-bench evaluate``'s table and the objectives ``spot-bench tune`` accepts are
all read from this table, each in its own order (:meth:`MetricTable.names`).

Every metric belongs to a score family (:mod:`spot_framework.scoring.families`),
which computes it: the built-in families' metrics are defined there. A plugin adds a
metric with the ``spot_register_metrics`` hook, either computed from the detection
counts (``from_counts``, the one thing every part of the framework has, down to the
shared-work evaluation of a tune) or as part of a score family with per-frame state of
its own (``registry.add_family``). It then appears in every output it names, after
the built-in ones. The table in effect is :func:`spot_framework.scoring.families.metric_table`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from spot_framework.scoring.detection import DetectionCounts

Better = Literal["max", "min"]

OUTPUTS = ("csv", "summary", "aggregates", "cells", "evaluate", "objective", "study")
"""Where a metric can be shown: ``results.csv``; the summary table ``run`` prints;
the report's dataset lines and its table of every cell; ``evaluate``'s table;
the objectives of ``tune`` (``samples.csv`` has a column for each); and the scores a
study runs its defaults, tuned and held-out configurations in full for (``study``:
its rows' ``default_X``, ``best_X`` and ``heldout_X``; F1 is always there)."""

LAST = 1000
"""A place after every built-in metric's, in any output."""


@dataclass(frozen=True)
class Metric:
    """One score.

    Parameters
    ----------
    name
        Its field in results.json and column in results.csv (``snake_case``).
    label
        Its header in printed tables.
    description
        One sentence: what it measures.
    better
        ``max`` or ``min``: which way is better (the best is starred, a tune
        maximises or minimises it); ``None`` for a count that is not ranked.
    combine
        How a dataset's figure is made from its sequences': ``pooled`` (computed
        from the summed detection counts), ``counts`` (from the summed CLEAR,
        identity or HOTA counts, as TrackEval's COMBINED row), ``summed``, or
        ``timing`` (frames over busy seconds), or ``mean`` (the mean of the
        sequences' values, as CDnet makes a category's figure from its videos').
    digits
        Decimals in printed tables.
    show
        Each output it appears in (:data:`OUTPUTS`) and its place there.
    from_counts
        For a plugin's metric: its value from a sequence's or a dataset's pooled
        detection counts (``None`` where it is undefined).
    optional
        Shown only where some row has a value (the pixel-level measures, which only
        sequences with pixel labels have).
    """

    name: str
    label: str
    description: str
    better: Better | None = "max"
    combine: Literal["pooled", "counts", "summed", "timing", "mean"] = "pooled"
    digits: int = 3
    show: Mapping[str, int] = field(default_factory=dict)
    from_counts: Callable[[DetectionCounts], float | int | None] | None = None
    optional: bool = False

    def __post_init__(self) -> None:
        unknown = set(self.show) - set(OUTPUTS)
        if unknown:
            raise ValueError(f"metric {self.name!r}: unknown outputs {sorted(unknown)}")

    def text(self, value: Any) -> str:
        """``value`` as a table shows it (``-`` for none)."""
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return "-"
        if isinstance(value, float):
            return f"{value:.{self.digits}f}"
        return str(value)

    def best(self, values: Iterable[Any]) -> Any:
        """The best of ``values`` (numbers only), or ``None``."""
        numbers = [v for v in values if isinstance(v, int | float) and not math.isnan(v)]
        if not numbers or self.better is None:
            return None
        return max(numbers) if self.better == "max" else min(numbers)


_COUNTED = {"precision", "recall", "f1", "tp", "fp", "fn", "seconds"}
"""The built-in objectives a tune's sample log computes itself."""


class MetricTable:
    """The metrics in effect: the built-in ones, then those plugins registered."""

    def __init__(self, metrics: Iterable[Metric] = (), *, stateful: Iterable[str] = ()) -> None:
        self._metrics: dict[str, Metric] = {}
        self._stateful = set(stateful)
        for metric in metrics:
            self.add(metric)

    def add(self, metric: Metric) -> None:
        if metric.name in self._metrics:
            raise ValueError(f"metric {metric.name!r} is already in the table")
        if "objective" in metric.show and not self._scores_samples(metric):
            raise ValueError(
                f"metric {metric.name!r}: a tune objective needs from_counts or a score "
                "family's per-frame state"
            )
        self._metrics[metric.name] = metric

    def _scores_samples(self, metric: Metric) -> bool:
        """A tune's samples have this metric: the sample log computes it, it comes
        from the detection counts, or a score family's state computes it."""
        return (
            metric.from_counts is not None
            or metric.name in _COUNTED
            or metric.name in self._stateful
        )

    def stateful(self) -> list[Metric]:
        """The metrics a plugin's score family computes with its own per-frame state."""
        return [m for m in self if m.name in self._stateful]

    def __getitem__(self, name: str) -> Metric:
        return self._metrics[name]

    def __contains__(self, name: object) -> bool:
        return name in self._metrics

    def __iter__(self) -> Iterator[Metric]:
        return iter(self._metrics.values())

    def shown(self, output: str) -> list[Metric]:
        """The metrics of one output, in their places there."""
        chosen = [m for m in self if output in m.show]
        return sorted(chosen, key=lambda m: m.show[output])  # stable: the table's order

    def names(self, output: str) -> list[str]:
        return [m.name for m in self.shown(output)]

    def present(self, output: str, rows: Iterable[Mapping[str, Any]]) -> list[Metric]:
        """The metrics of one output that ``rows`` have: every one not optional, and
        the optional ones some row has a value of."""
        rows = list(rows)
        return [
            m
            for m in self.shown(output)
            if not m.optional or any(row.get(m.name) is not None for row in rows)
        ]

    def derived(self) -> list[Metric]:
        """The metrics computed from detection counts by the framework (plugins')."""
        return [m for m in self if m.from_counts is not None]

    def from_counts(self, counts: DetectionCounts) -> dict[str, Any]:
        """Every derived metric's value for these counts."""
        return {m.name: _value(m, counts) for m in self.derived()}

    def objectives(self) -> dict[str, Better]:
        """What ``tune --objectives`` accepts, with the way each is better."""
        return {m.name: m.better for m in self.shown("objective") if m.better is not None}


def _value(metric: Metric, counts: DetectionCounts) -> Any:
    assert metric.from_counts is not None
    value = metric.from_counts(counts)
    return float(value) if isinstance(value, float) else value


def _places(**places: int) -> dict[str, int]:
    return places


BUILTIN = (
    Metric("precision", "P", "Matched detections over all detections.",
           show=_places(csv=1, summary=2, aggregates=1, cells=2, evaluate=4, objective=1)),
    Metric("recall", "R", "Matched ground-truth boxes over all ground-truth boxes.",
           show=_places(csv=2, summary=3, aggregates=2, cells=3, evaluate=5, objective=2)),
    Metric("f1", "F1", "The harmonic mean of precision and recall (the thesis's final "
           "objective).", show=_places(csv=3, summary=1, aggregates=3, cells=4, evaluate=6,
                                       objective=3)),
    Metric("mean_f1", "mean F1", "The mean of the sequences' F1 (a dataset's figure).",
           combine="summed", show=_places(aggregates=4)),
    Metric("tp", "TP", "Detections matched to a ground-truth box.", better="max",
           combine="summed", show=_places(csv=4, cells=5, evaluate=1, objective=4)),
    Metric("fp", "FP", "Detections matched to none.", better="min", combine="summed",
           show=_places(csv=5, cells=6, evaluate=2, objective=5)),
    Metric("fn", "FN", "Ground-truth boxes no detection matched.", better="min",
           combine="summed", show=_places(csv=6, cells=7, evaluate=3, objective=6)),
    Metric("mota", "MOTA", "CLEAR MOT accuracy.", combine="counts",
           show=_places(csv=7, summary=5, aggregates=5, cells=8, evaluate=8, study=2)),
    Metric("motp", "MOTP", "The mean 1 - IoU of the MOT matches (lower is better).",
           better="min", combine="counts", show=_places(csv=8)),
    Metric("motp_iou", "MOTP (IoU)", "TrackEval's MOTP: the mean IoU of the MOT matches "
           "(higher is better; 1 - motp).", combine="counts", show=_places(csv=8)),
    Metric("idf1", "IDF1", "The F1 of identities.", combine="counts",
           show=_places(csv=9, summary=6, aggregates=6, cells=9, evaluate=9, study=3)),
    Metric("idsw", "IDSW", "Identity switches.", better="min", combine="counts",
           show=_places(csv=10, cells=10, evaluate=10)),
    Metric("hota", "HOTA", "Higher-order tracking accuracy.", combine="counts",
           show=_places(csv=11, summary=4, aggregates=7, cells=11, evaluate=7, study=1)),
    Metric("seconds", "seconds", "Wall-clock seconds of the cell (a tune: of one "
           "configuration).", better="min", combine="summed", digits=2,
           show=_places(csv=12, objective=7)),
    Metric("fps", "fps", "Frames per second of the method's stages.", combine="timing",
           digits=1, show=_places(csv=13, summary=7, aggregates=8, cells=12)),
    # CDnet 2014's pixel-level measures: the final mask against pixel labels, over the
    # temporal ROI (scoring/pixels.py); a dataset's figure is the mean of its videos'
    Metric("pixel_f", "pixel F", "CDnet's F-measure of the final foreground mask.",
           combine="mean", optional=True,
           show=_places(csv=20, summary=8, aggregates=9, cells=13, evaluate=20)),
    Metric("pixel_precision", "pixel Pr", "CDnet's precision: foreground pixels on motion.",
           combine="mean", optional=True,
           show=_places(csv=21, aggregates=10, cells=14, evaluate=21)),
    Metric("pixel_recall", "pixel Re", "CDnet's recall: motion pixels found.",
           combine="mean", optional=True,
           show=_places(csv=22, aggregates=11, cells=15, evaluate=22)),
    Metric("pixel_specificity", "pixel Sp", "CDnet's specificity: background kept.",
           combine="mean", optional=True, show=_places(csv=23, evaluate=23)),
    Metric("pixel_fpr", "pixel FPR", "CDnet's false positive rate.", better="min",
           combine="mean", optional=True, show=_places(csv=24, evaluate=24)),
    Metric("pixel_fnr", "pixel FNR", "CDnet's false negative rate.", better="min",
           combine="mean", optional=True, show=_places(csv=25, evaluate=25)),
    Metric("pixel_pwc", "PWC", "CDnet's percentage of wrong classifications.", better="min",
           combine="mean", optional=True, digits=2,
           show=_places(csv=26, aggregates=12, cells=16, evaluate=26)),
)  # fmt: skip
"""The built-in metrics, in the order of results.csv (each computed by one of the
built-in score families, :mod:`spot_framework.scoring.families`)."""


def builtin_table() -> MetricTable:
    return MetricTable(BUILTIN)
