"""``spot-bench run``: methods x sequences, each cell an independent job.

Every cell is a job of :mod:`spot_framework.jobs`: in this process (``local``), on a
local process pool (``process``, ``--jobs N``) or on a Dask cluster
(``dask://HOST:PORT``). A cell's result is written
atomically to ``OUT/cells/<key>.json`` (temporary file, then rename) by the job that
computed it, keyed by a hash of the resolved method spec, the dataset spec, the
sequence, the scoring settings and the package version: a rerun skips finished
cells, an interrupted run loses only the cells in flight.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import json
import math
import os
import platform
import re
import tomllib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from spot_framework import _json as strict_json
from spot_framework.bench import CellResult, TrackCollector, run_cell
from spot_framework.datasets.base import open_dataset
from spot_framework.datasets.cache import default_limit, forget_sequences, sequence_for
from spot_framework.datasets.mot import write_mot_file
from spot_framework.errors import UsageError
from spot_framework.jobs import Execution, Job, JobExecutor, report_progress
from spot_framework.methods import Method, parse_method, resolve

ROW_FIELDS = (
    "method",
    "dataset",
    "sequence",
    "frames",
    "precision",
    "recall",
    "f1",
    "tp",
    "fp",
    "fn",
    "mota",
    "motp",
    "idf1",
    "idsw",
    "hota",
    "seconds",
    "fps",
    "status",
)


def package_version() -> str:
    from spot_framework import __version__

    return __version__


def scoring_version() -> int:
    from spot_framework import SCORING_VERSION

    return SCORING_VERSION


def slug(text: str) -> str:
    """A file-system-safe name for a label or spec, one per text.

    A text that is already a safe name of at most 80 characters is its own name;
    any other keeps a readable prefix and adds a hash of the whole text, so that two
    labels differing only past the cut, or only in replaced characters, never share
    a file.
    """
    cleaned = re.sub(r"[^A-Za-z0-9._+-]+", "_", text).strip("_")
    if cleaned == text and 0 < len(text) <= 80:
        return text
    digest = hashlib.sha256(text.encode()).hexdigest()[:10]
    return f"{cleaned[:60]}-{digest}" if cleaned else digest


@dataclass(frozen=True)
class CellSpec:
    """Everything a worker needs to run one cell (picklable, self-contained)."""

    label: str
    method_toml: str
    dataset: str
    sequence: str
    key: str
    protocol: str
    max_size: float | None
    mot_threshold: float
    out: str
    record: bool = False
    preview: bool = False
    record_format: str = "jpeg"
    record_quality: int = 90
    executor: str = "local"
    jobs: int = 1
    """How the run ran its cells: kept with each cell's fps, which depends on it."""
    reuse_frames: bool = False
    """Keep the sequence and its frames in this process for the next cells on it (set
    by :func:`run_cells` for in-process runs and pool workers, which end with the run)."""

    @property
    def tracks_path(self) -> Path:
        return (
            Path(self.out)
            / "tracks"
            / slug(self.label)
            / slug(self.dataset)
            / (f"{slug(self.sequence)}.txt")
        )

    @property
    def record_path(self) -> Path:
        return self._output("record", "mcap")

    @property
    def preview_path(self) -> Path:
        return self._output("preview", "mp4")

    def _output(self, kind: str, suffix: str) -> Path:
        folder = Path(self.out) / kind / slug(self.label) / slug(self.dataset)
        return folder / f"{slug(self.sequence)}.{suffix}"

    @property
    def outputs_complete(self) -> bool:
        """Whether a finished cell's outputs are all there and whole: its tracks file,
        and the recording (readable to its summary) and preview (a decodable frame)
        asked of it. A cell whose outputs are not is run again."""
        if not self.tracks_path.is_file():
            return False
        if self.record and not _mcap_complete(self.record_path):
            return False
        return not self.preview or _video_decodes(self.preview_path)

    @property
    def result_path(self) -> Path:
        return Path(self.out) / "cells" / f"{self.key}.json"

    @property
    def sequence_key(self) -> str:
        return f"{self.dataset}\0{self.sequence}"


def _mcap_complete(path: Path) -> bool:
    if not path.is_file():
        return False
    try:
        from mcap.reader import make_reader

        with open(path, "rb") as stream:
            return make_reader(stream).get_summary() is not None
    except Exception:  # any damage: the recording is written again
        return False


def _video_decodes(path: Path) -> bool:
    if not path.is_file():
        return False
    import cv2

    capture = cv2.VideoCapture(str(path))
    try:
        return bool(capture.isOpened() and capture.read()[0])
    finally:
        capture.release()


@contextlib.contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold ``out/.lock`` for a run: a second run on the same folder is refused at
    once (naming the process that holds it) instead of corrupting the first's files."""
    out.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    with open(out / ".lock", "a+", encoding="utf-8") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            raise UsageError(
                f"--out {out} is in use by another spot-bench run ({holder}); wait for it, "
                "or choose another --out"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()} on {platform.node()}\n")
        handle.flush()
        try:
            yield
        finally:
            handle.seek(0)
            handle.truncate()
            fcntl.flock(handle, fcntl.LOCK_UN)


def cell_key(
    method: Method,
    dataset: str,
    sequence: str,
    protocol: str,
    max_size: float | None,
    mot_threshold: float,
) -> str:
    text = json.dumps(
        [
            method.digest(),
            dataset,
            sequence,
            protocol,
            max_size,
            mot_threshold,
            package_version(),
            scoring_version(),
        ]
    )
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def plan_cells(
    methods: list[tuple[str, Method]],
    datasets: list[str],
    *,
    out: Path,
    protocol: str,
    max_size: float | None,
    mot_threshold: float,
    record: bool = False,
    preview: bool = False,
    record_format: str = "jpeg",
    record_quality: int = 90,
) -> list[CellSpec]:
    """The matrix methods x sequences, dataset by dataset.

    A label given twice is planned once; labels naming the same configuration (e.g.
    ``fd`` and ``fd:background.threshold=<its default>``) are kept, each reported
    under its own label, and computed once (their cells share a key).
    """
    import warnings

    unique: dict[str, Method] = {}
    for label, method in methods:
        if label in unique:
            warnings.warn(f"method {label!r} is given twice: run once", stacklevel=2)
        unique.setdefault(label, method)
    first_of: dict[str, str] = {}
    for label, method in unique.items():
        earlier = first_of.setdefault(method.digest(), label)
        if earlier != label:
            warnings.warn(
                f"{label!r} is the same configuration as {earlier!r}: computed once, "
                "reported under both labels",
                stacklevel=2,
            )
    methods = list(unique.items())
    cells = []
    for spec in datasets:
        for sequence in open_dataset(spec).sequences():
            for label, method in methods:
                key = cell_key(method, spec, sequence.name, protocol, max_size, mot_threshold)
                cells.append(
                    CellSpec(
                        label,
                        method.resolved_spec().to_toml(),
                        spec,
                        sequence.name,
                        key,
                        protocol,
                        max_size,
                        mot_threshold,
                        str(out),
                        record,
                        preview,
                        record_format=record_format,
                        record_quality=record_quality,
                    )
                )
    return cells


def _atomic_write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(text, encoding="utf-8")
    temporary.replace(path)


def execute_cell(cell: CellSpec) -> dict[str, Any]:
    """Run one cell and write its tracks and result (the job every executor runs)."""
    return _execute(cell)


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


def _execute(cell: CellSpec) -> dict[str, Any]:
    from spot_framework.recording import McapRecorder, PreviewWriter

    method = resolve(parse_method(tomllib.loads(cell.method_toml)))
    sequence = sequence_for(cell.dataset, cell.sequence, reuse=cell.reuse_frames)
    collector = TrackCollector()
    observers: list[Any] = []
    base = Path(cell.out)
    recorder = preview = None
    if cell.record:
        recorder = McapRecorder(
            cell.record_path,
            truth=sequence.ground_truth,
            image_format=cell.record_format,
            quality=cell.record_quality,
            metadata={
                "method": cell.label,
                "config": cell.method_toml,
                "dataset": cell.dataset,
                "sequence": cell.sequence,
                "version": package_version(),
                "scoring_version": str(scoring_version()),
            },
        )
        observers.append(recorder)
    if cell.preview:
        preview = PreviewWriter(
            cell.preview_path,
            truth=sequence.ground_truth,
            fps=sequence.fps,
        )
        observers.append(preview)

    def report(index: int) -> None:
        report_progress(cell.key, index + 1, sequence.num_frames)

    result = run_cell(
        method,
        sequence,
        dataset=cell.dataset,
        protocol=cell.protocol,
        max_size=cell.max_size,
        mot_threshold=cell.mot_threshold,
        on_frame=report,
        label=cell.label,
        observers=observers,
        collector=collector,
    )
    if recorder is not None:
        recorder.close(complete=result.status == "ok")
    if preview is not None:
        preview.close(complete=result.status == "ok")
    frames, ids, boxes = collector.arrays()
    write_mot_file(cell.tracks_path, frames, ids, boxes)
    row = result.as_row()
    row.update(key=cell.key, tracks=str(cell.tracks_path.relative_to(base)))
    row["timing"] = timing_conditions(cell.executor, cell.jobs)
    _atomic_write(cell.result_path, strict_json.dumps(row, indent=1))
    return row


def read_cells(out: Path) -> list[dict[str, Any]]:
    """Every cell row written under ``out/cells`` (a damaged file is skipped)."""
    rows = []
    for path in sorted((out / "cells").glob("*.json")):
        try:
            rows.append(json.loads(path.read_text(encoding="utf-8")))
        except (OSError, json.JSONDecodeError):
            continue  # a damaged file is simply recomputed
    return rows


def load_finished(out: Path) -> dict[str, dict[str, Any]]:
    """Cells already finished under ``out`` (failed cells are not finished)."""
    return {row["key"]: row for row in read_cells(out) if row.get("status") == "ok"}


@dataclass
class RunEvents:
    """Callbacks for progress display (all optional)."""

    on_cell_start: Callable[[CellSpec], None] | None = None
    on_frame: Callable[[str, int, int], None] | None = None
    on_cell_done: Callable[[CellSpec, dict[str, Any], bool], None] | None = None


def run_cells(
    cells: list[CellSpec],
    *,
    executor: str = "local",
    jobs: int = 1,
    force: bool = False,
    events: RunEvents | None = None,
    threads: int | None = None,
) -> list[dict[str, Any]]:
    """Run the cells not yet finished; returns every cell's row, in plan order.

    ``threads``: OpenCV threads per cell; by default all cores when cells run one
    at a time in this process, one per worker when they run in parallel. A cell
    whose worker died (alone, or on every Dask retry) is a failed cell.
    """
    events = events or RunEvents()
    execution = Execution(executor, jobs, threads)
    default_limit()  # a bad SPOT_FRAMEWORK_FRAME_CACHE_MB is a usage error, not failed cells
    out = Path(cells[0].out) if cells else Path(".")
    finished = {} if force else load_finished(out)
    rows: dict[str, dict[str, Any]] = {}
    for cell in cells:
        # a finished cell without the recording or preview asked now is run again
        if cell.key in finished and cell.outputs_complete:
            rows[cell.key] = finished[cell.key]
            if events.on_cell_done:
                events.on_cell_done(cell, finished[cell.key], True)
    # one run per configuration: aliases (labels of one configuration) share a key
    todo: dict[str, CellSpec] = {}
    for cell in cells:
        if cell.key not in rows:
            todo.setdefault(cell.key, cell)
    # frames are kept in memory only for a sequence that another cell will replay
    on_sequence: dict[str, int] = {}
    for cell in todo.values():
        on_sequence[cell.sequence_key] = on_sequence.get(cell.sequence_key, 0) + 1
    todo = {
        key: dataclasses.replace(
            c, reuse_frames=on_sequence[c.sequence_key] > 1, executor=executor, jobs=jobs
        )
        for key, c in todo.items()
    }
    work = [Job(key, _guarded, (c,), group=c.sequence_key) for key, c in todo.items()]

    def started(job: Job) -> None:
        if events.on_cell_start:
            events.on_cell_start(todo[job.key])

    try:
        with JobExecutor(execution, on_frame=events.on_frame) as pool:
            for done in pool.run(work, on_start=started):
                cell = todo[done.job.key]
                row = done.value if done.died is None else _failed_row(cell, done.died)
                rows[cell.key] = row
                if events.on_cell_done:
                    events.on_cell_done(cell, row, False)
    finally:
        forget_sequences()  # frames are kept for one run only: files may change after it
    return [labelled(rows[c.key], c.label) for c in cells if c.key in rows]


def labelled(row: dict[str, Any], label: str) -> dict[str, Any]:
    """A cell's row under the label it was asked for (an alias shares the row)."""
    return row if row["method"] == label else {**row, "method": label}


def _guarded(cell: CellSpec) -> dict[str, Any]:
    """A cell whose set-up fails (not only its stages) is a failed cell, not a crash."""
    try:
        return execute_cell(cell)
    except Exception as error:
        return _failed_row(cell, f"{type(error).__name__}: {error}")


def _failed_row(cell: CellSpec, error: str) -> dict[str, Any]:
    row = CellResult(cell.label, cell.dataset, cell.sequence, status="failed", error=error).as_row()
    row["key"] = cell.key
    return row


# -- outputs ----------------------------------------------------------------------


def scoring_label(row: dict[str, Any]) -> str:
    """How a cell (or aggregate) was scored: its protocol, with the size limit of the
    protocols that have one (``final, max size 35``)."""
    protocol = str(row.get("protocol", "final"))
    size = row.get("max_size")
    if protocol in ("problem2", "final") and size is not None:
        return f"{protocol}, max size {float(size):g}"
    return protocol


def is_scored(row: dict[str, Any]) -> bool:
    """A cell with a score: it finished, and its sequence has ground truth."""
    return row.get("status") == "ok" and row.get("f1") is not None


def left_out(rows: Iterable[dict[str, Any]]) -> dict[str, int]:
    """How many cells have no score, by reason (``failed``, ``no ground truth``)."""
    reasons: dict[str, int] = {}
    for row in rows:
        if not is_scored(row):
            reason = "failed" if row.get("status") != "ok" else "no ground truth"
            reasons[reason] = reasons.get(reason, 0) + 1
    return reasons


def aggregate(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (method, dataset, scoring label): the dataset figures of the scored cells.

    Detection counts are pooled, CLEAR, identity and HOTA combined as TrackEval's
    COMBINED row (:func:`spot_framework.scoring.sequence.combine`); fps over all
    frames. Cells without a score (failed, or without ground truth) are left out,
    and counted under ``left_out``; a group with none scored has no score at all.
    """
    from spot_framework.scoring.sequence import SCORE_KEYS, combine

    # cells scored another way (a merged report's runs) are never pooled together
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["method"], row["dataset"], scoring_label(row)), []).append(row)
    result = []
    for (method, dataset, _), members in groups.items():
        ok = [m for m in members if m["status"] == "ok"]
        scored = [m for m in ok if is_scored(m)]
        busy = sum(m["frames"] / m["fps"] for m in ok if m.get("fps"))
        frames = sum(m["frames"] for m in ok)
        combined = combine(scored) if scored else dict.fromkeys(SCORE_KEYS)
        combined.pop("frames", None)
        timings = {timing_label(m.get("timing")) for m in ok}
        # fps measured under different conditions do not pool into one figure
        timing = timings.pop() if len(timings) == 1 else ("mixed" if timings else None)
        result.append(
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
                "seconds": sum(m["seconds"] for m in ok),
                "fps": frames / busy if busy and timing != "mixed" else None,
                "timing": timing,
                "status": "ok" if len(ok) == len(members) else f"{len(members) - len(ok)} failed",
                "protocol": members[0].get("protocol", "final"),
                "max_size": members[0].get("max_size"),
            }
        )
    return result


def write_results(out: Path, rows: list[dict[str, Any]], *, meta: dict[str, Any]) -> None:
    """``results.json`` (cells, aggregates, run settings) and ``results.csv``."""
    aggregates = aggregate(rows)
    document = {"meta": meta, "cells": rows, "aggregates": aggregates}
    _atomic_write(out / "results.json", strict_json.dumps(document, indent=2))
    path = out / "results.csv"
    temporary = path.with_name(".results.csv.tmp")
    with open(temporary, "w", newline="", encoding="utf-8") as handle:
        # how each row was scored, so that the file says it without results.json
        # "level" tells a sequence's row from a dataset's line (whose sequence is empty)
        columns = ["level", *ROW_FIELDS, "protocol", "max_size", "error"]
        writer = csv.DictWriter(handle, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        for row in [*rows, *aggregates]:
            line = {k: _csv_value(row.get(k)) for k in columns}
            line["level"] = row.get("level", "sequence")
            writer.writerow(line)
    temporary.replace(path)


def _csv_value(value: Any) -> Any:
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return "" if value is None else value


def write_configs(out: Path, methods: list[tuple[str, Method]]) -> None:
    """``config/<label>.toml``: the fully resolved specs, to repeat the run exactly."""
    for label, method in methods:
        _atomic_write(out / "config" / f"{slug(label)}.toml", method.resolved_spec().to_toml())
