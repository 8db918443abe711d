"""A run's results, apart from running it: the cells' rows, their aggregation per
method and dataset, and ``results.json`` / ``results.csv``.

The runner writes what this module reads; the report and the command line read it
too, without importing the runner.
"""

from __future__ import annotations

import csv
import json
import math
import os
import platform
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any, TypeVar

from spot_framework import strict_json
from spot_framework.files import atomic_open, atomic_write

RowT = TypeVar("RowT", bound="ResultRow")


class ResultRow(Mapping[str, Any]):
    """One row of results: typed fields as attributes, the scores by the metric
    table's names, and the JSON object it is written as, in its own key order.

    A row reads as a mapping too (``row["f1"]``, ``row.get("hota")``), as the
    report and the tables do, because its scores are the metric table's and a
    plugin's metric is one more key. Rows are not changed once made.
    """

    REQUIRED: tuple[str, ...] = ("method", "dataset")

    def __init__(self, fields: Mapping[str, Any]) -> None:
        self._fields = dict(fields)

    @classmethod
    def from_json(cls: type[RowT], document: Any) -> RowT:
        """A row from its JSON object; ``ValueError`` for anything that is not one."""
        if not isinstance(document, dict):
            raise ValueError(f"a result row is a JSON object, not {type(document).__name__}")
        missing = [k for k in cls.REQUIRED if not isinstance(document.get(k), str)]
        if missing:
            raise ValueError(f"a result row needs {', '.join(missing)}")
        return cls(document)

    def to_json(self) -> dict[str, Any]:
        """The JSON object, in the key order it was made with."""
        return dict(self._fields)

    def __getitem__(self, name: str) -> Any:
        return self._fields[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._fields)

    def __len__(self) -> int:
        return len(self._fields)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, ResultRow):
            return self._fields == other._fields
        return isinstance(other, Mapping) and self._fields == dict(other)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.method!r}, {self.dataset!r}, {self.status!r})"

    def score(self, name: str) -> Any:
        """A metric's value by its name in the metric table (``None`` when absent)."""
        return self._fields.get(name)

    @property
    def method(self) -> str:
        return str(self._fields["method"])

    @property
    def dataset(self) -> str:
        return str(self._fields["dataset"])

    @property
    def status(self) -> str:
        return str(self._fields.get("status", "ok"))

    @property
    def frames(self) -> int:
        return int(self._fields.get("frames") or 0)

    @property
    def protocol(self) -> str:
        return str(self._fields.get("protocol", "final"))

    @property
    def max_size(self) -> float | None:
        size = self._fields.get("max_size")
        return None if size is None else float(size)

    @property
    def scoring(self) -> str:
        """How the row was scored, as one label (:func:`scoring_label`)."""
        return scoring_label(self._fields)

    @property
    def scored(self) -> bool:
        """It finished, and its sequence has ground truth."""
        return is_scored(self._fields)


class CellRow(ResultRow):
    """One cell's result: a method on one sequence (results.json's ``cells``)."""

    REQUIRED = ("key", "method", "dataset", "sequence")

    @property
    def key(self) -> str:
        return str(self._fields["key"])

    @property
    def sequence(self) -> str:
        return str(self._fields["sequence"])

    @property
    def error(self) -> str | None:
        error = self._fields.get("error")
        return None if error is None else str(error)

    @property
    def tracks(self) -> str | None:
        """The cell's tracks file, relative to the run's folder."""
        tracks = self._fields.get("tracks")
        return None if tracks is None else str(tracks)

    @property
    def timing(self) -> dict[str, Any] | None:
        """What the cell's fps depend on (executor, jobs, threads, CPU)."""
        timing = self._fields.get("timing")
        return dict(timing) if isinstance(timing, dict) else None

    def labelled(self, label: str) -> CellRow:
        """The row under the label it was asked for (an alias shares the row)."""
        return self if self.method == label else CellRow({**self._fields, "method": label})


class AggregateRow(ResultRow):
    """A dataset line: the figures of one method's scored cells on one dataset."""

    @property
    def cells(self) -> int:
        return int(self._fields.get("cells") or 0)

    @property
    def scored_cells(self) -> int:
        return int(self._fields.get("scored") or 0)

    @property
    def left_out(self) -> dict[str, int]:
        return dict(self._fields.get("left_out") or {})


def row_fields(rows: Iterable[Mapping[str, Any]] = ()) -> list[str]:
    """The columns of results.csv around its level, scoring and error: what a row is,
    its metrics (the metric table's ``csv`` ones that ``rows`` have, in their order),
    its status."""
    from spot_framework.scoring.families import metric_table

    metrics = [m.name for m in metric_table().present("csv", rows)]
    return ["method", "dataset", "sequence", "frames", *metrics, "status"]


def package_version() -> str:
    from spot_framework import __version__

    return __version__


def scoring_version() -> int:
    from spot_framework import SCORING_VERSION

    return SCORING_VERSION


def cpu_model() -> str:
    """The processor's model name (``/proc/cpuinfo``), or what the platform says."""
    info = Path("/proc/cpuinfo")  # Linux; elsewhere the platform's own word
    lines = info.read_text(encoding="utf-8").splitlines() if info.is_file() else []
    names = [line.partition(":")[2].strip() for line in lines if line.startswith("model name")]
    return names[0] if names else platform.processor() or platform.machine()


def timing_conditions(executor: str, jobs: int) -> dict[str, Any]:
    """What a cell's fps depends on besides the method: how many cells shared the
    machine, with how many OpenCV threads each, on which processor."""
    import cv2

    return {
        "executor": "dask" if executor.startswith("dask://") else executor,
        "jobs": jobs,
        "threads": cv2.getNumThreads(),
        "cpus": os.cpu_count(),
        "cpu": cpu_model(),
    }


def timing_label(timing: dict[str, Any] | None) -> str:
    """One line for a cell's timing conditions (``unknown`` for a cell without)."""
    if not timing:
        return "unknown"
    jobs = f"{timing['jobs']} job{'s' if timing['jobs'] != 1 else ''}"
    return (
        f"{timing['executor']}, {jobs}, {timing['threads']} OpenCV threads each, "
        f"{timing['cpus']} CPUs ({timing['cpu']})"
    )


def read_cells(out: Path, *, newest_only: bool = False) -> list[CellRow]:
    """Every cell row written under ``out/cells``. A damaged file, or one that is not
    a cell's row (``null``, a list, an object without its key, method, dataset and
    sequence), is skipped with a warning: its cell is simply run again.

    ``newest_only``: of rows for the same method label, dataset, sequence and scoring
    (an earlier configuration or data behind the same label, left by a run that was
    killed before it wrote results.json), only the newest file's, with a warning, so
    that a rebuilt report never pools two configurations under one label.
    """
    import warnings

    found: list[tuple[int, CellRow]] = []
    for path in sorted((out / "cells").glob("*.json")):
        try:
            row = CellRow.from_json(json.loads(path.read_text(encoding="utf-8")))
            found.append((path.stat().st_mtime_ns, row))
        except (OSError, ValueError, UnicodeDecodeError):  # JSONDecodeError included
            warnings.warn(f"{path}: not a cell's result: ignored", stacklevel=2)
    if not newest_only:
        return [row for _, row in found]
    newest: dict[tuple[str, ...], tuple[int, CellRow]] = {}
    for written, row in found:
        cell = (row.method, row.dataset, str(row.get("sequence")), scoring_label(row))
        if cell in newest:
            older = min(newest[cell], (written, row), key=lambda item: item[0])[1]
            warnings.warn(
                f"{out}: two results for {row.method} on {row.get('sequence')} "
                f"({row.dataset}); the older one (cell {older.key}, another configuration "
                "or data behind the same label) is left out",
                stacklevel=2,
            )
        if cell not in newest or written >= newest[cell][0]:
            newest[cell] = (written, row)
    return [row for _, row in newest.values()]


def load_finished(out: Path) -> dict[str, CellRow]:
    """Cells already finished under ``out`` (failed cells are not finished)."""
    return {row.key: row for row in read_cells(out) if row.status == "ok"}


def scoring_label(row: Mapping[str, Any]) -> str:
    """How a cell (or aggregate) was scored: its protocol, with the size limit of the
    protocols that have one (``no size limit`` where the sequence has none, as CDnet's
    and a plain video's), and the MOT threshold (``final, max size 35, MOT any
    overlap``; ``MOT IoU 0.5``). A row from before cells recorded their MOT threshold
    has none in its label."""
    protocol = str(row.get("protocol", "final"))
    size = row.get("max_size")
    label = protocol
    if protocol in ("problem2", "final"):  # the protocols with a size limit say theirs
        label += f", max size {float(size):g}" if size is not None else ", no size limit"
    return label + mot_label(row.get("mot_threshold"))


def mot_label(threshold: float | None) -> str:
    """``, MOT any overlap`` or ``, MOT IoU 0.5`` (empty when not recorded)."""
    if threshold is None:
        return ""
    if float(threshold) <= 1e-6:  # 'any': TrackEval's epsilon
        return ", MOT any overlap"
    return f", MOT IoU {float(threshold):g}"


def rankings_disagree(
    aggregates: Iterable[Mapping[str, Any]], first: str = "f1", second: str = "hota"
) -> list[str]:
    """Where two measures name a different best method on a dataset (per scoring):
    one sentence each, e.g. the thesis's F1 under ``final`` against HOTA, which also
    weighs how well the boxes sit and how long identities hold."""
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for row in aggregates:
        if isinstance(row.get(first), float) and isinstance(row.get(second), float):
            groups.setdefault((row["dataset"], scoring_label(row)), []).append(row)
    notes = []
    for (dataset, _), rows in groups.items():
        if len(rows) < 2:
            continue
        by_first = max(rows, key=lambda r: r[first])
        by_second = max(rows, key=lambda r: r[second])
        if by_first["method"] != by_second["method"]:
            notes.append(
                f"{dataset}: {first.upper()} ranks {by_first['method']} first "
                f"({by_first[first]:.3f}; {second.upper()} {by_first[second]:.3f}), "
                f"{second.upper()} ranks {by_second['method']} first "
                f"({by_second[second]:.3f}; {first.upper()} {by_second[first]:.3f})"
            )
    return notes


def is_scored(row: Mapping[str, Any]) -> bool:
    """A cell with a score: it finished, and its sequence has ground truth."""
    return row.get("status") == "ok" and row.get("f1") is not None


def left_out(rows: Iterable[Mapping[str, Any]]) -> dict[str, int]:
    """How many cells have no score, by reason (``failed``, ``no ground truth``)."""
    reasons: dict[str, int] = {}
    for row in rows:
        if not is_scored(row):
            reason = "failed" if row.get("status") != "ok" else "no ground truth"
            reasons[reason] = reasons.get(reason, 0) + 1
    return reasons


def aggregate(rows: Iterable[Mapping[str, Any]]) -> list[AggregateRow]:
    """Per (method, dataset, scoring label): the dataset figures of the scored cells.

    Detection counts are pooled, CLEAR, identity and HOTA combined as TrackEval's
    COMBINED row (:func:`spot_framework.scoring.sequence.combine`); fps over all
    frames. Cells without a score (failed, or without ground truth) are left out,
    and counted under ``left_out``; a group with none scored has no score at all.
    """
    from spot_framework.scoring.families import score_families
    from spot_framework.scoring.sequence import combine

    families = score_families()

    # cells scored another way (a merged report's runs) are never pooled together
    groups: dict[tuple[str, str, str], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["method"], row["dataset"], scoring_label(row)), []).append(row)
    result = []
    for (method, dataset, _), members in groups.items():
        ok = [m for m in members if m["status"] == "ok"]
        scored = [dict(m) for m in ok if is_scored(m)]
        frames = sum(m["frames"] for m in ok)
        cost: dict[str, Any] = {}
        for family in families.at("cell"):  # timing: summed seconds, frames / busy seconds
            cost |= family.combine(ok)
        combined = combine(scored, families) if scored else dict.fromkeys(families.score_keys())
        combined.pop("frames", None)
        timings = {timing_label(m.get("timing")) for m in ok}
        # fps measured under different conditions do not pool into one figure
        timing = timings.pop() if len(timings) == 1 else ("mixed" if timings else None)
        line = AggregateRow(
            {
                "method": method,
                "dataset": dataset,
                "sequence": None,  # a dataset line: see "level"
                "level": "dataset",
                "frames": frames,
                **combined,
                "cells": len(members),
                "scored": len(scored),
                "left_out": left_out(members),
                "seconds": cost["seconds"],
                "fps": cost["fps"] if timing != "mixed" else None,
                "timing": timing,
                "status": "ok" if len(ok) == len(members) else f"{len(members) - len(ok)} failed",
                "protocol": members[0].get("protocol", "final"),
                "max_size": members[0].get("max_size"),
                "mot_threshold": members[0].get("mot_threshold"),
            }
        )
        result.append(line)
    return result


def write_results(out: Path, rows: list[CellRow], *, meta: dict[str, Any]) -> None:
    """``results.json`` (cells, aggregates, run settings) and ``results.csv``."""
    aggregates = aggregate(rows)
    document = {
        "meta": meta,
        "cells": [row.to_json() for row in rows],
        "aggregates": [line.to_json() for line in aggregates],
    }
    atomic_write(out / "results.json", strict_json.dumps(document, indent=2))
    with atomic_open(out / "results.csv", "w", newline="") as handle:
        # how each row was scored, so that the file says it without results.json
        # "level" tells a sequence's row from a dataset's line (whose sequence is empty)
        columns = [
            "level",
            *row_fields([*rows, *aggregates]),
            "protocol",
            "max_size",
            "mot_threshold",
            "error",
        ]
        writer = csv.DictWriter(handle, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        for row in [*rows, *aggregates]:
            line = {k: _csv_value(row.get(k)) for k in columns}
            line["level"] = row.get("level", "sequence")
            writer.writerow(line)


def _csv_value(value: Any) -> Any:
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return "" if value is None else value
