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
import dataclasses
import hashlib
import json
import math
import os
import time
import tomllib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from spot_framework import strict_json
from spot_framework.bench import CellResult, TrackCollector, run_cell
from spot_framework.datasets.base import data_fingerprint
from spot_framework.datasets.cache import default_limit, forget_sequences, sequence_for
from spot_framework.datasets.mot import write_mot_file
from spot_framework.datasets.opening import open_dataset
from spot_framework.errors import DiskFullError, disk_full, interrupts_held
from spot_framework.files import atomic_write, locked, slug, sweep_temporaries
from spot_framework.jobs import Execution, Job, JobExecutor, report_progress, time_limit
from spot_framework.methods import Method, parse_method, resolve
from spot_framework.results import (
    CellRow,
    aggregate,
    cpu_model,
    load_finished,
    package_version,
    scoring_version,
    timing_conditions,
    write_results,
)
from spot_framework.scoring.settings import Scoring


@dataclass(frozen=True)
class Outputs:
    """What a run writes per cell besides its tracks: an MCAP recording (its frames
    JPEG at ``record_quality``, or PNG) and an annotated preview video."""

    record: bool = False
    preview: bool = False
    record_format: str = "jpeg"
    record_quality: int = 90


@dataclass(frozen=True)
class CellSpec:
    """Everything a worker needs to run one cell (picklable, self-contained)."""

    label: str
    method_toml: str
    dataset: str
    sequence: str
    key: str
    scoring: Scoring
    out: str
    outputs: Outputs = Outputs()
    executor: str = "local"
    jobs: int = 1
    """How the run ran its cells: kept with each cell's fps, which depends on it."""
    timeout: float | None = None
    """Seconds the cell may take; past them it is stopped and failed."""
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

    @property
    def strip_path(self) -> Path:
        """The cell's strip of marked frames (``report.html`` shows it)."""
        return self._output("strips", "jpg")

    def _output(self, kind: str, suffix: str) -> Path:
        folder = Path(self.out) / kind / slug(self.label) / slug(self.dataset)
        return folder / f"{slug(self.sequence)}.{suffix}"

    @property
    def outputs_complete(self) -> bool:
        """Whether a finished cell's outputs are all there and whole: its tracks file,
        and the recording (readable to its summary) and preview (a decodable frame)
        asked of it, the recording's frames in the format and quality asked now. A cell
        whose outputs are not is run again."""
        if not self.tracks_path.is_file():
            return False
        if self.outputs.record and not _mcap_complete(self.record_path, self.outputs):
            return False
        return not self.outputs.preview or _video_decodes(self.preview_path)

    @property
    def result_path(self) -> Path:
        return Path(self.out) / "cells" / f"{self.key}.json"

    @property
    def sequence_key(self) -> str:
        return f"{self.dataset}\0{self.sequence}"


class CellTimeout(Exception):
    """A cell ran past ``--cell-timeout``: raised inside it, it fails the cell."""


@contextlib.contextmanager
def cell_timeout(seconds: float | None) -> Iterator[None]:
    """Stop what runs inside after ``seconds`` by raising :class:`CellTimeout` in it
    (see :func:`spot_framework.jobs.time_limit`: the main thread only; a stage stuck
    inside a C call that never returns to Python is not reached)."""
    with time_limit(
        seconds, lambda: CellTimeout(f"the cell ran past its {seconds:g} s (--cell-timeout)")
    ):
        yield


def _tracks_agree(row: Any, cell: CellSpec) -> bool:
    """A finished cell's tracks file holds tracks if its scores counted any (an
    emptied file is not taken for the cell's output)."""
    counted = (row.get("tp") or 0) + (row.get("fp") or 0)
    return not counted or cell.tracks_path.stat().st_size > 0


def _mcap_complete(path: Path, outputs: Outputs) -> bool:
    """Whether a recording is readable to its summary and its frames are in the format
    (and, for JPEG, the quality) ``outputs`` asks; one written before the format was
    recorded in its metadata was JPEG at quality 90."""
    if not path.is_file():
        return False
    try:
        from mcap.reader import make_reader

        with open(path, "rb") as stream:
            reader = make_reader(stream)
            if reader.get_summary() is None:
                return False
            written = {"image_format": "jpeg", "image_quality": "90"}
            for record in reader.iter_metadata():
                if record.name == "spot-framework":
                    written.update(record.metadata)
    except Exception:  # any damage: the recording is written again
        return False
    if written["image_format"] != outputs.record_format:
        return False
    return outputs.record_format != "jpeg" or written["image_quality"] == str(
        outputs.record_quality
    )


def _video_decodes(path: Path) -> bool:
    if not path.is_file():
        return False
    import cv2

    capture = cv2.VideoCapture(str(path))
    try:
        return bool(capture.isOpened() and capture.read()[0])
    finally:
        capture.release()


def cell_key(method: Method, dataset: str, sequence: str, scoring: Scoring, data: str = "") -> str:
    """A cell's name: a hash of what its result depends on (``data``: the sequence's
    :func:`~spot_framework.datasets.base.data_fingerprint`)."""
    parts: list[Any] = [
        method.digest(),
        dataset,
        sequence,
        *scoring.key(),
        package_version(),
        scoring_version(),
    ]
    if data:  # a rendered scene has none: its key is what it was before fingerprints
        parts.append(data)
    text = json.dumps(parts)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def plan_cells(
    methods: list[tuple[str, Method]],
    datasets: list[str],
    *,
    out: Path,
    scoring: Scoring,
    outputs: Outputs = Outputs(),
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
    cells = []
    for spec in datasets:
        for sequence in open_dataset(spec).sequences():
            data = data_fingerprint(sequence)
            for label, method in unique.items():
                cells.append(
                    CellSpec(
                        label,
                        method.resolved_spec().to_toml(),
                        spec,
                        sequence.name,
                        cell_key(method, spec, sequence.name, scoring, data),
                        scoring,
                        str(out),
                        outputs,
                    )
                )
    return cells


class _Progress:
    """Tells the caller of the job how many of the cell's frames are done."""

    def __init__(self, key: str, total: int) -> None:
        self.key, self.total = key, total

    def on_frame(self, frame: Any, preprocessed: Any, result: Any) -> None:
        report_progress(self.key, result.index + 1, self.total)


def execute_cell(cell: CellSpec) -> dict[str, Any]:
    """Run one cell and write its tracks and result (the job every executor runs)."""
    return _execute(cell)


def _close_all(writers: tuple[Any, ...], *, complete: bool) -> None:
    """Close every writer of a cell (each removes its temporary file unless it is
    complete), all of them even when one fails (a full disk); the first error is
    raised once all are closed."""
    failure: BaseException | None = None
    for writer in writers:
        if writer is None:
            continue
        try:
            writer.close(complete=complete and failure is None)
        except BaseException as error:  # noqa: BLE001 - raised below, once all are closed
            failure = failure or error
    if failure is not None:
        raise failure


def _execute(cell: CellSpec) -> dict[str, Any]:
    from spot_framework.preview import PreviewWriter
    from spot_framework.recording import McapRecorder
    from spot_framework.strips import StripWriter

    method = resolve(parse_method(tomllib.loads(cell.method_toml)))
    sequence = sequence_for(cell.dataset, cell.sequence, reuse=cell.reuse_frames)
    collector = TrackCollector()
    observers: list[Any] = []
    base = Path(cell.out)
    recorder = preview = None
    if cell.outputs.record:
        recorder = McapRecorder(
            cell.record_path,
            truth=sequence.ground_truth,
            image_format=cell.outputs.record_format,
            quality=cell.outputs.record_quality,
            metadata={
                "method": cell.label,
                "config": cell.method_toml,
                "dataset": cell.dataset,
                "sequence": cell.sequence,
                "version": package_version(),
                "scoring_version": str(scoring_version()),
                "image_format": cell.outputs.record_format,
                "image_quality": str(cell.outputs.record_quality),
            },
        )
        observers.append(recorder)
    if cell.outputs.preview:
        preview = PreviewWriter(
            cell.preview_path,
            truth=sequence.ground_truth,
            fps=sequence.fps,
            label=cell.label,
            sequence=cell.sequence,
        )
        observers.append(preview)
    strip = None
    if sequence.ground_truth is not None:
        strip = StripWriter(
            cell.strip_path,
            truth=sequence.ground_truth,
            count=sequence.num_frames,
            scored=getattr(sequence, "scored_frames", None),
        )
        observers.append(strip)

    try:
        with cell_timeout(cell.timeout):
            result = run_cell(
                method,
                sequence,
                dataset=cell.dataset,
                scoring=cell.scoring,
                label=cell.label,
                observers=[collector, *observers, _Progress(cell.key, sequence.num_frames)],
            )
    except BaseException:  # interrupted (Ctrl-C, SIGTERM): no half-written file is left
        _close_all((recorder, preview, strip), complete=False)
        raise
    _close_all((recorder, preview, strip), complete=result.status == "ok")
    frames, ids, boxes = collector.arrays()
    write_mot_file(cell.tracks_path, frames, ids, boxes)
    row = result.as_row()
    row.update(key=cell.key, tracks=str(cell.tracks_path.relative_to(base)))
    row["timing"] = timing_conditions(cell.executor, cell.jobs)
    atomic_write(cell.result_path, strict_json.dumps(row, indent=1))
    return row


@dataclass
class RunEvents:
    """Callbacks for progress display (all optional)."""

    on_plan: Callable[[int], None] | None = None
    """Told how many cells the run has, before any runs."""
    on_cell_start: Callable[[CellSpec], None] | None = None
    on_frame: Callable[[str, int, int], None] | None = None
    on_cell_done: Callable[[CellSpec, CellRow, bool], None] | None = None


def run_cells(
    cells: list[CellSpec],
    *,
    execution: Execution = Execution(),
    force: bool = False,
    events: RunEvents | None = None,
) -> list[CellRow]:
    """Run the cells not yet finished; returns every cell's row, in plan order.

    A cell whose worker died (alone, or on every Dask retry) is a failed cell.
    """
    events = events or RunEvents()
    if events.on_plan:
        events.on_plan(len(cells))
    default_limit()  # a bad SPOT_FRAMEWORK_FRAME_CACHE_MB is a usage error, not failed cells
    out = Path(cells[0].out) if cells else Path(".")
    finished = {} if force else load_finished(out)
    rows: dict[str, CellRow] = {}
    for cell in cells:
        # a finished cell without the recording or preview asked now is run again
        whole = cell.key in finished and cell.outputs_complete
        if whole and _tracks_agree(finished[cell.key], cell):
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
            c,
            reuse_frames=on_sequence[c.sequence_key] > 1,
            executor=execution.executor,
            jobs=execution.jobs,
            timeout=execution.timeout,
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
                row = CellRow(done.value if done.died is None else _failed_row(cell, done.died))
                rows[cell.key] = row
                if events.on_cell_done:
                    events.on_cell_done(cell, row, False)
    finally:
        forget_sequences()  # frames are kept for one run only: files may change after it
    return [rows[c.key].labelled(c.label) for c in cells if c.key in rows]


def _guarded(cell: CellSpec) -> dict[str, Any]:
    """A cell whose set-up fails (not only its stages) is a failed cell, not a crash."""
    try:
        return execute_cell(cell)
    except Exception as error:
        if disk_full(error):  # the disk's, not the cell's: every later cell would fail too
            raise
        return _failed_row(cell, f"{type(error).__name__}: {error}")


def _failed_row(cell: CellSpec, error: str) -> dict[str, Any]:
    row = CellResult(cell.label, cell.dataset, cell.sequence, status="failed", error=error).as_row()
    row["key"] = cell.key
    return row


# -- outputs ----------------------------------------------------------------------


def write_configs(out: Path, methods: list[tuple[str, Method]]) -> None:
    """``config/<label>.toml``: the fully resolved specs, to repeat the run exactly."""
    for label, method in methods:
        atomic_write(out / "config" / f"{slug(label)}.toml", method.resolved_spec().to_toml())


@dataclass
class RunOutcome:
    """What :func:`run` did: its cells, the rows of those that finished, its meta, and
    why it stopped early, if it did (``interrupted``: Ctrl-C or SIGTERM; ``stopped``:
    an error of the framework's own)."""

    out: Path
    cells: list[CellSpec]
    rows: list[CellRow]
    meta: dict[str, Any]
    interrupted: KeyboardInterrupt | None = None
    stopped: Exception | None = None

    @property
    def failed(self) -> list[CellRow]:
        """The rows of the cells that failed (a stage raised, or its worker died)."""
        return [row for row in self.rows if row["status"] != "ok"]

    def raise_if_stopped(self) -> None:
        """Re-raise what stopped the run, if anything did."""
        if self.stopped is not None:
            raise self.stopped
        if self.interrupted is not None:
            raise self.interrupted


def run_meta(
    methods: list[tuple[str, Method]], datasets: list[str], scoring: Scoring, execution: Execution
) -> dict[str, Any]:
    """``results.json``'s ``meta``: what was run, how it was scored, on what."""
    return {
        "methods": [name for name, _ in methods],
        "datasets": list(datasets),
        **scoring.as_meta(),
        "version": package_version(),
        "scoring_version": scoring_version(),
        # what this invocation's fps depend on (each cell keeps its own, under "timing")
        "timing": {
            "executor": execution.executor,
            "jobs": execution.jobs,
            "threads": execution.threads
            if execution.threads is not None
            else ("all cores" if execution.jobs == 1 else 1),
            "cpus": os.cpu_count(),
            "cpu": cpu_model(),
        },
    }


def run(
    methods: list[tuple[str, Method]],
    datasets: list[str],
    *,
    out: Path,
    scoring: Scoring = Scoring(),
    execution: Execution = Execution(),
    outputs: Outputs = Outputs(),
    force: bool = False,
    events: RunEvents | None = None,
) -> RunOutcome:
    """Run methods x sequences into ``out`` with every guarantee ``spot-bench run`` has.

    Every option is checked (the plan made) before anything is written; ``out`` is
    locked for the run (a second run on it is refused); each cell's result is written
    as it finishes and a rerun skips finished cells; when the run is interrupted or
    stopped by an error, ``results.json`` and ``report.md`` are still written for
    the cells that finished, and the outcome says what stopped it
    (:meth:`RunOutcome.raise_if_stopped`).
    """
    from spot_framework.report import preload_plotting, write_report

    cells = plan_cells(methods, datasets, out=out, scoring=scoring, outputs=outputs)
    with locked(out, "run"):
        sweep_temporaries(out)  # what a killed run left half-written
        write_configs(out, methods)
        if outputs.record:  # the Foxglove layout beside the recordings it shows
            from spot_framework.recording import foxglove_layout

            layout = foxglove_layout().read_text(encoding="utf-8")
            atomic_write(out / "record" / "foxglove-layout.json", layout)
        meta = run_meta(methods, datasets, scoring, execution)
        if not execution.inline:
            preload_plotting()  # this process only waits while the cells run
        outcome = RunOutcome(out, cells, [], meta)
        interim = _InterimResults(out, cells, meta)
        events = dataclasses.replace(events or RunEvents(), on_cell_done=interim.then(events))
        try:
            outcome.rows = run_cells(cells, execution=execution, force=force, events=events)
        except KeyboardInterrupt as error:  # Ctrl-C, or SIGTERM
            outcome.interrupted = error
        except Exception as error:  # a bug: reported once the finished cells are written
            outcome.stopped = error
            if isinstance(error, OSError) and disk_full(error):
                outcome.stopped = _disk_full_error(error, out)
        if outcome.interrupted is not None or outcome.stopped is not None:
            keys = {cell.key for cell in cells}
            outcome.rows = [row for row in load_finished(out).values() if row["key"] in keys]
        # an interrupt while these are written waits for them (the run then ends as it asked)
        with interrupts_held() as held:
            try:
                write_results(out, outcome.rows, meta=meta)
                write_report(out, outcome.rows, aggregate(outcome.rows))
            except OSError as error:
                if not disk_full(error):
                    raise
                outcome.stopped = _disk_full_error(error, out, summaries=False)
        if held and outcome.interrupted is None:
            outcome.interrupted = held[0]
    return outcome


class _InterimResults:
    """``results.json`` kept current while the cells run, so that a run ended by what
    nothing can catch (a segfault in an in-process stage, SIGKILL) leaves the cells it
    finished in it too. Its meta says it is incomplete (``"incomplete"``); the run's
    last write replaces it. It is rewritten after each cell; once a write takes over
    ``quick`` seconds (a run of very many cells), only when the time since the last
    is ten times what that one took."""

    quick = 0.05

    def __init__(self, out: Path, cells: list[CellSpec], meta: dict[str, Any]) -> None:
        self.out, self.cells, self.meta = out, cells, meta
        self.rows: dict[str, CellRow] = {}
        self.written = -math.inf  # when it was last written
        self.cost = 0.0  # how long that took

    def then(self, events: RunEvents | None) -> Callable[[CellSpec, CellRow, bool], None]:
        """The run's ``on_cell_done``: this, then the caller's own."""
        told = events.on_cell_done if events is not None else None

        def done(cell: CellSpec, row: CellRow, reused: bool) -> None:
            self.rows[cell.key] = row
            since = time.monotonic() - self.written
            if not reused and (self.cost < self.quick or since >= 10 * self.cost):
                self.write()
            if told is not None:
                told(cell, row, reused)

        return done

    def write(self) -> None:
        start = time.monotonic()
        rows = [self.rows[c.key].labelled(c.label) for c in self.cells if c.key in self.rows]
        incomplete = f"{len(rows)} of {len(self.cells)} cells; the run had not ended"
        write_results(self.out, rows, meta={**self.meta, "incomplete": incomplete})
        self.written = time.monotonic()
        self.cost = self.written - start


def _disk_full_error(error: OSError, out: Path, *, summaries: bool = True) -> DiskFullError:
    """What to say when the disk fills: what was being written, what is kept, what to do."""
    where = f" writing {error.filename}" if error.filename else ""
    finished = len(list((out / "cells").glob("*.json"))) if (out / "cells").is_dir() else 0
    kept = (
        "results.json and report.md hold them"
        if summaries
        else f"results.json and report.md could not be written either: run spot-bench "
        f"report {out} once there is space"
    )
    return DiskFullError(
        f"the disk is full ({error.strerror}{where}): the {finished} finished cells are "
        f"in {out / 'cells'} ({kept}); free some space and rerun with --out {out} to "
        "resume"
    )
