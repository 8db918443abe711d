"""The ``spot-bench`` command line.

Errors that are the user's (a bad name, path or value) are printed as one sentence,
without a traceback, and exit with 2; other failures exit with 1.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import click

from spot_framework import _json as strict_json
from spot_framework._warnings import show_each_warning_once
from spot_framework.errors import SpotError

F = TypeVar("F", bound=Callable[..., Any])


def _keep_numbers_whole(table: Any) -> Any:
    """Right-aligned (number) columns never shrink below their widest cell: on a narrow
    terminal the text columns fold instead, and no number is cut (``0.96...``)."""
    from rich.text import Text

    for column in table.columns:
        if column.justify == "right":
            cells = [*column._cells, column.header]
            widest = max(
                (Text.from_markup(c).cell_len if isinstance(c, str) else 1 for c in cells),
                default=1,
            )
            column.min_width = widest
            column.no_wrap = True
    return table


def _narrowest(table: Any) -> int:
    """The width of a table with every column at its minimum, padding and rules."""
    return sum((c.min_width or 1) + 2 for c in table.columns) + len(table.columns) + 1


def _print_fitted(build: Callable[[list[str]], Any], keys: list[str], keep: int) -> None:
    """Print ``build(keys)``, leaving out the last keys (beyond the first ``keep``) while
    the table, its numbers kept whole, would be wider than the terminal."""
    console = _console()
    shown = list(keys)
    while True:
        table = _keep_numbers_whole(build(shown))
        if _narrowest(table) <= console.width or len(shown) <= keep:
            break
        shown.pop()
    left_out = keys[len(shown) :]
    if left_out:
        note = f"left out at this width: {', '.join(left_out)} (--json has them)"
        table.caption = f"{table.caption}; {note}" if table.caption else note
        table.caption_justify = "left"
    console.print(table)


def _console(stderr: bool = False) -> Any:
    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    # outside a terminal (logs, CI) rich would assume 80 columns: too narrow for tables
    width = None if stream.isatty() else 160
    return Console(stderr=stderr, highlight=False, width=width)


class _Progress:
    """A long command's progress on standard error: a live bar in a terminal; in a log
    (no terminal), a plain line at most every ``every`` seconds and one at the end."""

    def __init__(self, label: str, every: float = 30.0) -> None:
        self.label = label
        self.every = every
        self.console = _console(stderr=True)
        self.bar: Any = None
        self.task: Any = None
        self.start = 0.0
        self.printed = 0.0
        self.last: tuple[int, int | None] | None = None

    def __enter__(self) -> _Progress:
        import time

        self.start = self.printed = time.monotonic()
        if self.console.is_terminal:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

            columns = (BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
            self.bar = Progress(self.label, *columns, console=self.console, transient=True)
            self.bar.__enter__()
            self.task = self.bar.add_task(self.label, total=None)
        return self

    def update(self, done: int, total: int | None) -> None:
        """``done`` of ``total`` (None, or fewer than done: the count alone)."""
        import time

        known = total if total is not None and total >= done else None
        self.last = (done, known)
        if self.bar is not None:
            self.bar.update(self.task, completed=done, total=known)
            return
        now = time.monotonic()
        if now - self.printed >= self.every:
            self.printed = now
            self._line(done, known, now)

    def _line(self, done: int, total: int | None, now: float) -> None:
        minutes, seconds = divmod(int(now - self.start), 60)
        share = f"/{total} ({100 * done / total:.0f} %)" if total else ""
        click.echo(f"{self.label}: {done}{share}, {minutes}m{seconds:02d}s", err=True)

    def __exit__(self, *exc: object) -> None:
        import time

        if self.bar is not None:
            self.bar.__exit__(*exc)
        elif self.last is not None:
            self._line(*self.last, time.monotonic())


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="spot-framework", prog_name="spot-framework")
def cli() -> None:
    """Detect and track small, low-contrast moving objects; benchmark the methods.

    Methods are compositions of stage plugins (Spot, frame differencing, MOG2, ...);
    `spot-bench list` shows what is installed.
    """


@cli.command()
def version() -> None:
    """Print the version of spot-framework and of its key dependencies."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    for name in ("spot-framework", "numpy", "opencv-python-headless", "pluggy", "pydantic"):
        try:
            click.echo(f"{name} {dist_version(name)}")
        except PackageNotFoundError:
            click.echo(f"{name} (not installed)")


def _field_rows(config_cls: Any) -> list[dict[str, Any]]:
    rows = []
    for field_name, info in config_cls.model_fields.items():
        default = info.get_default(call_default_factory=True)
        limits = []
        for meta in info.metadata:
            for attr, symbol in (("ge", ">="), ("gt", ">"), ("le", "<="), ("lt", "<")):
                value = getattr(meta, attr, None)
                if value is not None:
                    limits.append(f"{symbol}{value}")
        rows.append(
            {
                "name": field_name,
                "type": getattr(info.annotation, "__name__", str(info.annotation)),
                "default": default,
                "range": " ".join(limits),
                "description": info.description or "",
            }
        )
    return rows


def _catalogue_document(verbose: bool) -> dict[str, Any]:
    from spot_framework.registry import get_catalogue
    from spot_framework.stages import STAGE_KINDS

    catalogue = get_catalogue()
    stages: dict[str, list[dict[str, Any]]] = {}
    for kind in STAGE_KINDS:
        stages[kind] = []
        for entry in catalogue.stages_of(kind):
            item: dict[str, Any] = {
                "name": entry.name,
                "plugin": entry.plugin,
                "description": entry.description,
            }
            if verbose:
                item["config"] = _field_rows(entry.cls.Config)
            stages[kind].append(item)
    from spot_framework.errors import ConfigError
    from spot_framework.methods import method_spec

    methods = []
    unreadable: list[dict[str, str]] = []
    for registered in sorted(catalogue.methods.values(), key=lambda m: m.name):
        try:
            spec = method_spec(registered)
        except ConfigError as error:  # a method file that does not parse: say so here
            unreadable.append(
                {"name": f"{registered.plugin} (method {registered.name})", "error": str(error)}
            )
            continue
        methods.append(
            {
                "name": registered.name,
                "plugin": registered.plugin,
                "description": spec.description,
                "stages": {k: s.use for k, s in spec.stages.items()},
                # kinds the method file leaves out run the identity stage: say which
                "identity": [k for k in STAGE_KINDS if k not in spec.stages],
                "space": list(spec.space),
                "configurations": math.prod(len(r.grid()) for r in spec.space.values())
                if spec.space
                else 0,
                "source": str(registered.source) if registered.source else None,
            }
        )
    datasets = [
        {"kind": d.kind, "plugin": d.plugin, "description": d.description}
        for d in sorted(catalogue.datasets.values(), key=lambda d: d.kind)
    ]
    plugins = [
        {"name": p.name, "source": p.source, "hooks": p.hooks} for p in catalogue.plugins.values()
    ]
    broken = [{"name": name, "error": error} for name, error in catalogue.broken.items()]
    broken += unreadable
    return {
        "stages": stages,
        "methods": methods,
        "datasets": datasets,
        "plugins": plugins,
        "broken": broken,
    }


@cli.command("list")
@click.option("--verbose", "-v", is_flag=True, help="Show each stage's config fields.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON document.")
def list_command(verbose: bool, as_json: bool) -> None:
    """List the installed plugins: stages by kind, methods, datasets, broken plugins."""
    document = _catalogue_document(verbose)
    if as_json:
        click.echo(strict_json.dumps(document, indent=2, default=str))
        return
    from rich.table import Table

    console = _console()
    for kind, entries in document["stages"].items():
        table = Table(title=f"{kind} stages", title_justify="left", show_edge=False)
        table.add_column("name", style="bold")
        table.add_column("plugin")
        table.add_column("description")
        for item in entries:
            table.add_row(item["name"], item["plugin"], item["description"])
        console.print(table)
        if verbose:
            for item in entries:
                if not item["config"]:
                    continue
                fields = Table(title=f"  {item['name']} config", title_justify="left")
                for column in ("name", "type", "default", "range", "description"):
                    fields.add_column(column)
                for row in item["config"]:
                    fields.add_row(
                        *(str(row[c]) for c in ("name", "type", "default", "range", "description"))
                    )
                console.print(fields)
    table = Table(title="methods", title_justify="left", show_edge=False)
    columns = ("name", "plugin", "description", "tune space")
    for column in (*columns, "identity stages") if verbose else columns:
        table.add_column(column)
    for item in document["methods"]:
        space = (
            f"{len(item['space'])} parameters, {item['configurations']:,} configurations"
            + (": " + ", ".join(item["space"]) if verbose else "")
            if item["space"]
            else "-"
        )
        row = [item["name"], item["plugin"], item["description"], space]
        if verbose:  # a left-out kind passes its input through: worth seeing
            row.append(", ".join(item["identity"]) or "-")
        table.add_row(*row)
    console.print(table)
    table = Table(title="datasets", title_justify="left", show_edge=False)
    for column in ("kind", "plugin", "description"):
        table.add_column(column)
    for item in document["datasets"]:
        table.add_row(item["kind"], item["plugin"], item["description"])
    console.print(table)
    if document["broken"]:
        table = Table(title="broken plugins", title_justify="left", show_edge=False)
        table.add_column("plugin", style="red")
        table.add_column("error")
        for item in document["broken"]:
            table.add_row(item["name"], item["error"])
        console.print(table)


DEFAULT_DATASETS = "synthetic-viso,synthetic-baboon"


# options that mean the same in every command that takes them
_pool_option = click.option(
    "--pool",
    type=click.IntRange(0, None),
    default=None,
    help="sherlock, on a space larger than this: candidates its models predict per step "
    "(a fresh random draw, with the measured front's neighbours; default 50000; 0: all).",
)


def _pool(pool: int | None) -> int | None:
    """``--pool`` as the explorers take it: the default when not given, None for 0."""
    from spot_framework.tuning.explorers import DEFAULT_POOL

    return DEFAULT_POOL if pool is None else (pool or None)


_protocol_option = click.option(
    "--protocol",
    default="final",
    show_default=True,
    help="How detections are matched and counted: final, problem1, problem2, iou:T or "
    "distance:D (docs/evaluation.md).",
)


def _max_size_option(default_help: str) -> Callable[[F], F]:
    """``--max-size``, whose default differs: a run knows each sequence's own."""
    return click.option(
        "--max-size",
        type=click.FloatRange(min=0, min_open=True),
        default=None,
        help=f"Largest detection width/height counted (problem2, final); {default_help}.",
    )


_methods_option = click.option(
    "--methods",
    "-m",
    required=True,
    help="Comma-separated method names, .toml paths or NAME:kind.field=value overrides.",
)
_datasets_option = click.option(
    "--datasets",
    "-d",
    default=DEFAULT_DATASETS,
    show_default=True,
    help="Comma-separated dataset specs, KIND[:ARGUMENT][:key=value,...].",
)
_mot_threshold_option = click.option(
    "--mot-threshold",
    default="any",
    show_default=True,
    help="IoU for a MOT match: 'any' overlap (VISO) or e.g. 0.5 (MOTChallenge).",
)


@cli.command()
@_methods_option
@_datasets_option
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Output folder (default: a new folder under ./spot-results/). Rerunning "
    "with the same folder skips finished cells.",
)
@_protocol_option
@_max_size_option("default: each sequence's own (VISO 35, baboons 55)")
@_mot_threshold_option
@click.option("--record", is_flag=True, help="Write one MCAP file per cell (Foxglove).")
@click.option(
    "--record-format",
    type=click.Choice(["jpeg", "png"]),
    default="jpeg",
    show_default=True,
    help="Frames in the MCAP file: JPEG, or PNG (lossless, about ten times larger).",
)
@click.option(
    "--record-quality",
    type=click.IntRange(1, 100),
    default=90,
    show_default=True,
    help="JPEG quality of the recorded frames.",
)
@click.option("--preview", is_flag=True, help="Write an annotated MP4 per cell.")
@click.option(
    "--jobs",
    "-j",
    type=click.IntRange(1, 256),
    default=1,
    show_default=True,
    help="Cells run at once (a local process pool when > 1).",
)
@click.option(
    "--executor",
    default=None,
    help="local (in-process), process, or dask://HOST:PORT "
    "(default: local, or process with --jobs > 1).",
)
@click.option(
    "--threads",
    type=click.IntRange(1, 256),
    default=None,
    help="OpenCV threads per cell (default: all cores with one job, 1 per parallel job).",
)
@click.option("--force", is_flag=True, help="Rerun cells that are already finished.")
@click.option(
    "--json", "as_json", is_flag=True, help="Print results.json (meta, cells, aggregates)."
)
def run(
    methods: str,
    datasets: str,
    out: Path | None,
    protocol: str,
    max_size: float | None,
    mot_threshold: str,
    record: bool,
    record_format: str,
    record_quality: int,
    preview: bool,
    jobs: int,
    executor: str | None,
    threads: int | None,
    force: bool,
    as_json: bool,
) -> None:
    """Run methods on datasets, score every method x sequence cell, write a report."""
    import datetime

    _check_size_limit(protocol)
    _check_jobs(executor, jobs)
    from spot_framework._pool import start_workers_early

    start_workers_early(executor, jobs)  # its imports overlap with ours and the planning
    from spot_framework import runner
    from spot_framework.methods import load_method
    from spot_framework.report import preload_plotting, write_report
    from spot_framework.scoring.detection import parse_protocol
    from spot_framework.scoring.sequence import parse_mot_threshold

    chosen = parse_protocol(protocol)
    threshold = parse_mot_threshold(mot_threshold)
    resolved = [(name, load_method(name)) for name in _split_specs(methods)]
    specs = _split_specs(datasets)
    if out is None:
        stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
        out = Path("spot-results") / stamp
    out.mkdir(parents=True, exist_ok=True)
    with runner.locked(out):  # a second run on this --out is refused at once
        cells = runner.plan_cells(
            resolved,
            specs,
            out=out,
            protocol=chosen,
            max_size=max_size,
            mot_threshold=threshold,
            record=record,
            preview=preview,
            record_format=record_format,
            record_quality=record_quality,
        )
        runner.write_configs(out, resolved)
        meta: dict[str, Any] = {
            "methods": [n for n, _ in resolved],
            "datasets": specs,
            "protocol": chosen,
            "max_size": max_size,
            "mot_threshold": threshold,
            "version": runner.package_version(),
            "scoring_version": runner.scoring_version(),
        }
        executor = executor or ("process" if jobs > 1 else "local")
        # what this invocation's fps depend on (each cell keeps its own, under "timing")
        meta["timing"] = {
            "executor": executor,
            "jobs": jobs,
            "threads": threads if threads is not None else ("all cores" if jobs == 1 else 1),
            "cpus": os.cpu_count(),
            "cpu": runner.cpu_model(),
        }
        if executor != "local":
            preload_plotting()  # this process only waits while the cells run
        rows: list[dict[str, Any]] = []
        interrupted: KeyboardInterrupt | None = None
        stopped: Exception | None = None
        try:
            rows = _run_with_progress(
                cells, executor=executor, jobs=jobs, threads=threads, force=force, quiet=as_json
            )
        except KeyboardInterrupt as error:  # Ctrl-C, or SIGTERM
            interrupted = error
        except Exception as error:  # a bug: reported once the finished cells are written
            stopped = error
        if interrupted is not None or stopped is not None:  # the finished cells get results
            rows = [
                r for r in runner.load_finished(out).values() if r["key"] in {c.key for c in cells}
            ]
        runner.write_results(out, rows, meta=meta)
        write_report(out, rows, runner.aggregate(rows))
        if stopped is not None:
            click.echo(
                f"the run stopped: {len(rows)} of {len(cells)} cells finished, their results "
                f"are in {out}; rerun with --out {out} to resume",
                err=True,
            )
            raise stopped
        if as_json:
            # the same document as results.json: meta, cells and aggregates
            click.echo((out / "results.json").read_text(encoding="utf-8"))
        else:
            _print_summary(runner.aggregate(rows), chosen)
            click.echo(f"results, tracks and report.md in {out}", err=True)
        if interrupted is not None:
            click.echo(
                f"interrupted: {len(rows)} of {len(cells)} cells finished; rerun with "
                f"--out {out} to resume",
                err=True,
            )
            sys.exit(_interrupt_code(interrupted))
        failed = [r for r in rows if r["status"] != "ok"]
        for row in failed:
            click.echo(
                f"error: {row['method']} on {row['sequence']} failed: {row.get('error')}", err=True
            )
        if failed:
            sys.exit(1)


def _run_with_progress(
    cells: list[Any],
    *,
    executor: str,
    jobs: int,
    threads: int | None,
    force: bool,
    quiet: bool,
) -> list[dict[str, Any]]:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from spot_framework import runner

    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[note]}"),
        TimeElapsedColumn(),
        console=_console(stderr=True),
        transient=True,
        disable=quiet,
    ) as progress:
        overall = progress.add_task("cells", total=len(cells), note="")
        tasks: dict[str, Any] = {}
        started: dict[str, float] = {}

        def start(cell: Any) -> None:
            import time

            if cell.key in tasks:  # started again: its pool broke under it
                progress.remove_task(tasks.pop(cell.key))
            started[cell.key] = time.perf_counter()
            tasks[cell.key] = progress.add_task(
                f"  {cell.label} on {cell.sequence}", total=None, note=""
            )

        def frame(key: str, done: int, total: int) -> None:
            import time

            if key in tasks:
                elapsed = time.perf_counter() - started[key]
                progress.update(
                    tasks[key],
                    completed=done,
                    total=total,
                    note=f"{done / elapsed:.1f} fps" if elapsed > 0 else "",
                )

        def finish(cell: Any, row: dict[str, Any], skipped: bool) -> None:
            if cell.key in tasks:
                progress.remove_task(tasks.pop(cell.key))
            note = "skipped (finished before)" if skipped else f"{row['method']} done"
            progress.update(overall, advance=1, note=note)

        events = runner.RunEvents(on_cell_start=start, on_frame=frame, on_cell_done=finish)
        return runner.run_cells(
            cells, executor=executor, jobs=jobs, threads=threads, force=force, events=events
        )


def _print_summary(aggregates: list[dict[str, Any]], protocol: str) -> None:
    import math

    from rich.table import Table

    columns = [  # most wanted first: on a narrow terminal the last ones are left out
        ("f1", "F1"),
        ("precision", "P"),
        ("recall", "R"),
        ("hota", "HOTA"),
        ("mota", "MOTA"),
        ("idf1", "IDF1"),
        ("fps", "fps"),
    ]
    best = {}
    # fps measured under different conditions (a resumed run's cells) are not ranked
    comparable = len({a.get("timing") for a in aggregates if a.get("fps") is not None}) <= 1
    for key, _ in columns:
        values = [
            a[key] for a in aggregates if isinstance(a.get(key), float) and not math.isnan(a[key])
        ]
        best[key] = max(values) if values and (key != "fps" or comparable) else None

    def text(a: dict[str, Any], key: str) -> str:
        value = a.get(key)
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return "-"
        shown = f"{value:.1f}" if key == "fps" else f"{value:.3f}"
        return f"[bold green]{shown}*[/]" if value == best[key] else shown

    headers = dict(columns)

    def build(shown: list[str]) -> Any:
        table = Table(
            title=f"method x dataset (protocol {protocol}; * best in column)",
            title_justify="left",
        )
        table.add_column("method", overflow="fold", min_width=12)
        table.add_column("dataset", overflow="fold", min_width=12)
        for key in shown:
            table.add_column(headers[key], justify="right")
        table.add_column("status", justify="right")
        for a in aggregates:
            table.add_row(a["method"], a["dataset"], *(text(a, k) for k in shown), a["status"])
        return table

    _print_fitted(build, [k for k, _ in columns], keep=3)  # F1, P and R always


@cli.command()
@click.argument("runs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Where to write the merged report (default: the first run's folder).",
)
def report(runs: tuple[Path, ...], out: Path | None) -> None:
    """Rebuild report.md from finished runs, merging several into one comparison (or a
    study folder's report from its study.json)."""
    from spot_framework import runner
    from spot_framework.report import load_run, merge_runs, write_report

    studies = [r for r in runs if (r / "study.json").is_file()]
    if studies:
        from spot_framework.tuning.study import load_study, write_study

        if len(studies) != len(runs) or out is not None:
            raise click.UsageError("a study folder is rebuilt alone, in place (no --out)")
        for folder in studies:
            write_study(folder, load_study(folder))
            click.echo(f"wrote {folder / 'report.md'}")
        return
    for run in runs:  # a run killed before it wrote results.json: rebuilt from its cells
        if not (run / "results.json").is_file() and (run / "cells").is_dir():
            rows = runner.read_cells(run)
            runner.write_results(run, rows, meta={"rebuilt_from": "cells/"})
            click.echo(f"{run}: no results.json; rebuilt it from {len(rows)} cells", err=True)
    documents = [load_run(r) for r in runs]
    cells = merge_runs(documents)
    target = out or runs[0]
    path = write_report(
        target,
        cells,
        runner.aggregate(cells),
        title="spot-bench comparison" if len(runs) > 1 else "spot-bench results",
        sources=[str(r) for r in runs] if len(runs) > 1 else None,
    )
    click.echo(f"wrote {path}")


def _split_specs(text: str) -> list[str]:
    """Split a comma-separated list whose items may carry ``:k.f=v,k.f=v`` overrides."""
    import re

    parts = re.split(r",(?![a-z_]+\.[a-z_][a-z0-9_]*=)(?![a-z_][a-z0-9_]*=)", text)
    return [p.strip() for p in parts if p.strip()]


@cli.group()
def dataset() -> None:
    """Make synthetic sequences in VISO's layout; print dataset statistics."""


@dataset.command("make")
@click.argument("preset")
@click.option(
    "--out",
    "out",
    required=True,
    type=click.Path(file_okay=False, path_type=Path),
    help="Folder to write img/, gt/gt.txt and seqinfo.ini into.",
)
@click.option(
    "--quality",
    default=95,
    show_default=True,
    type=click.IntRange(1, 100),
    help="JPEG quality of the written frames.",
)
@click.option("--force", is_flag=True, help="Clear a non-empty --out folder first.")
def dataset_make(preset: str, out: Path, quality: int, force: bool) -> None:
    """Write a synthetic scene (viso or baboon, with options: viso:frames=60,seed=2)."""
    import shutil

    from spot_framework.datasets.base import open_dataset
    from spot_framework.datasets.stats import export_viso

    kind, _, options = preset.partition(":")
    if kind in ("viso", "baboon"):
        kind = f"synthetic-{kind}"
    if not kind.startswith("synthetic-"):
        raise click.UsageError(f"PRESET must be viso or baboon (with options), got {preset!r}")
    spec = f"{kind}:{options}" if options else kind
    sequences = list(open_dataset(spec).sequences())
    if out.is_dir() and any(out.iterdir()):
        # writing over an earlier scene leaves its extra frames and mixes the two
        if not force:
            raise click.UsageError(f"--out {out} is not empty: choose another, or add --force")
        shutil.rmtree(out)
    for sequence in sequences:
        target = out if len(sequences) == 1 else out / sequence.name
        export_viso(sequence, target, quality=quality)
        click.echo(f"wrote {sequence.num_frames} frames of {sequence.name} to {target}")


@dataset.command("stats")
@click.argument("spec")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
@click.option("--no-luminance", is_flag=True, help="Skip reading frames (counts only).")
def dataset_stats(spec: str, as_json: bool, no_luminance: bool) -> None:
    """Frames, size, tracks, boxes per frame, mean target size and luminance."""
    from spot_framework.datasets.base import open_dataset
    from spot_framework.datasets.stats import sequence_stats

    rows = [
        sequence_stats(s, with_luminance=not no_luminance).as_dict()
        for s in open_dataset(spec).sequences()
    ]
    if as_json:
        click.echo(strict_json.dumps(rows, indent=2))
        return
    from rich.table import Table

    table = Table(title=f"dataset {spec}", title_justify="left")
    for header in (
        "sequence",
        "frames",
        "size",
        "tracks",
        "boxes",
        "per frame",
        "mean w x h",
        "luminance",
    ):
        table.add_column(header, overflow="fold")
    for row in rows:
        lum = row["mean_luminance"]
        table.add_row(
            str(row["sequence"]),
            str(row["frames"]),
            f"{row['width']}x{row['height']}",
            str(row["tracks"]),
            str(row["boxes"]),
            f"{row['boxes_per_frame']:.1f}",
            f"{row['mean_width']:.1f} x {row['mean_height']:.1f}",
            "-" if lum is None else f"{lum:.3f}",
        )
    _console().print(table)


@cli.command()
@click.option(
    "--gt",
    "gt",
    required=True,
    type=click.Path(path_type=Path),
    help="Ground truth: a gt.txt, a sequence folder, or a folder of sequences.",
)
@click.option(
    "--pred",
    "pred",
    required=True,
    type=click.Path(path_type=Path),
    help="Predictions: a result file, or a folder of SEQ.txt files.",
)
@_protocol_option
@_max_size_option("default: no limit")
@_mot_threshold_option
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def evaluate(
    gt: Path, pred: Path, protocol: str, max_size: float | None, mot_threshold: str, as_json: bool
) -> None:
    """Score MOTChallenge result files (ours or anyone's) against ground truth."""
    _check_size_limit(protocol)
    from spot_framework.scoring.detection import parse_protocol
    from spot_framework.scoring.evaluate import evaluate as run_evaluation
    from spot_framework.scoring.sequence import parse_mot_threshold

    report = run_evaluation(
        gt,
        pred,
        protocol=parse_protocol(protocol),
        max_size=max_size,
        mot_threshold=parse_mot_threshold(mot_threshold),
    )
    if as_json:
        click.echo(strict_json.dumps(report, indent=2))
        return
    from rich.table import Table

    rows = list(report["sequences"].items()) + [("combined", report["combined"])]

    def build(shown: list[str]) -> Any:
        table = Table(
            title=f"protocol {protocol}, max size {max_size}, MOT threshold {mot_threshold}",
            title_justify="left",
        )
        table.add_column("sequence", overflow="fold", min_width=12)
        for key in shown:
            table.add_column(key, justify="right")
        for name, row in rows:
            table.add_row(name, *(_fmt(row.get(k)) for k in shown))
        return table

    keys = ["tp", "fp", "fn", "precision", "recall", "f1", "hota", "mota", "idf1", "idsw"]
    _print_fitted(build, keys, keep=6)


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value)


@cli.command()
@click.option("--method", "method_name", default=None, help="Method whose [space] to explore.")
@click.option(
    "--datasets",
    "-d",
    default=DEFAULT_DATASETS,
    show_default=True,
    help="Dataset specs (with --method).",
)
@click.option(
    "--strategy",
    type=click.Choice(["grid", "random", "sherlock"]),
    default="grid",
    show_default=True,
    help="Exhaustive grid (shared work), random, or active learning.",
)
@click.option("--budget", default=None, help="Samples, N or P% of the space (default: all).")
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Output folder; rerunning with it never recomputes a sample.",
)
@click.option("--seed", default=0, show_default=True, type=int)
@_protocol_option
@_max_size_option("default: each sequence's own (VISO 35, baboons 55)")
@click.option(
    "--table",
    type=click.Path(path_type=Path),
    default=None,
    help="Explore a CSV of precomputed samples instead of a method.",
)
@click.option(
    "--knobs",
    default="knob_*",
    show_default=True,
    help="With --table: the knob columns (comma-separated glob patterns).",
)
@click.option("--minimise", default="", help="With --table: objectives to minimise.")
@click.option("--maximise", default="", help="With --table: objectives to maximise.")
@click.option(
    "--objectives",
    default="precision,recall",
    show_default=True,
    help="With --method: objectives (precision, recall, f1, tp: maximised; fp, fn, "
    "seconds: minimised). sherlock takes two or three.",
)
@click.option(
    "--reference",
    type=click.Path(path_type=Path),
    default=None,
    help="With --method: a CSV of a reference front (objective columns, optional "
    "'sequence'); summary.json gets the ADRS to it.",
)
@click.option(
    "--transfer",
    type=click.Path(path_type=Path),
    default=None,
    help="With --method: an earlier run's samples.csv; its sequences' Pareto "
    "configurations are scored here against each sequence's own front.",
)
@click.option(
    "--jobs",
    "-j",
    type=click.IntRange(1, 256),
    default=1,
    show_default=True,
    help="With --method: batches of configurations scored at once (a process pool).",
)
@click.option(
    "--executor",
    default=None,
    help="With --method: local, process or dask://HOST:PORT (default: local, or "
    "process with --jobs > 1).",
)
@click.option(
    "--surrogate",
    default=None,
    help="sherlock's surrogate model: rbf+rf (default), auto (rbf alone for an objective "
    "it predicts well, else rbf+rf), rf, et, rbf, gp or ensemble; or one per objective, "
    "comma-separated, in the order of the objectives (e.g. rbf,rbf+rf).",
)
@click.option(
    "--patience",
    type=click.IntRange(1, None),
    default=None,
    help="sherlock: stop after this many samples in a row that did not enter the front.",
)
@click.option(
    "--batch",
    type=click.IntRange(1, 256),
    default=None,
    help="sherlock: configurations proposed per step and scored together (default: "
    "--jobs). The samples depend on it, not on the executor.",
)
@_pool_option
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def tune(
    method_name: str | None,
    datasets: str,
    strategy: str,
    budget: str | None,
    out: Path | None,
    seed: int,
    protocol: str,
    max_size: float | None,
    table: Path | None,
    knobs: str,
    minimise: str,
    maximise: str,
    objectives: str,
    reference: Path | None,
    transfer: Path | None,
    jobs: int,
    executor: str | None,
    surrogate: str | None,
    patience: int | None,
    batch: int | None,
    pool: int | None,
    as_json: bool,
) -> None:
    """Explore a method's design space for the Pareto front of precision and recall."""
    import datetime

    if (method_name is None) == (table is None):
        raise click.UsageError("give either --method or --table")
    if table is not None:
        method_only = ("datasets", "objectives", "protocol", "max_size", "reference", "transfer")
        _refuse_given((*method_only, "jobs", "executor", "batch", "pool"), "with --method only")
    else:
        _refuse_given(("knobs", "minimise", "maximise"), "with --table only")
    if strategy != "sherlock":
        _refuse_given(
            ("surrogate", "patience", "batch", "pool"), f"to --strategy sherlock, not {strategy}"
        )
    _check_size_limit(protocol)
    if table is None:
        from spot_framework._pool import start_workers_early

        start_workers_early(executor, jobs)  # its imports overlap with ours

    from spot_framework.scoring.detection import parse_protocol
    from spot_framework.tuning.log import parse_objectives
    from spot_framework.tuning.table import tune_table
    from spot_framework.tuning.tune import tune_method

    if out is None:
        out = Path("spot-results") / ("tune-" + datetime.datetime.now().strftime("%Y%m%d-%H%M%S"))
    out.mkdir(parents=True, exist_ok=True)
    if table is not None:
        lower = [c for c in minimise.split(",") if c]
        upper = [c for c in maximise.split(",") if c]
        if not lower and not upper:
            raise click.UsageError("--table needs --minimise and/or --maximise columns")
        summary = tune_table(
            table,
            knobs=knobs,
            minimise=lower,
            maximise=upper,
            strategy=strategy,
            budget=budget,
            out=out,
            seed=seed,
            surrogate=surrogate,
            patience=patience,
        )
    else:
        from spot_framework.methods import load_method

        assert method_name is not None
        with _Progress("samples") as bar:
            summary = tune_method(
                load_method(method_name),
                _split_specs(datasets),
                strategy=strategy,
                budget=budget,
                out=out,
                seed=seed,
                protocol=parse_protocol(protocol),
                max_size=max_size,
                objectives=parse_objectives(objectives),
                reference=reference,
                transfer=transfer,
                executor=executor or ("process" if jobs > 1 else "local"),
                jobs=jobs,
                surrogate=surrogate,
                patience=patience,
                batch=batch,
                pool=_pool(pool),
                progress=bar.update,
            )
    if as_json:
        click.echo(strict_json.dumps(summary, indent=2))
        return
    _print_tune_summary(summary)
    _print_fronts(summary, out)
    click.echo(f"wrote samples.csv, pareto*.csv and summary.json to {out}", err=True)


@cli.command()
@_methods_option
@_datasets_option
@click.option(
    "--budget",
    type=click.IntRange(0, None),
    default=20,
    show_default=True,
    help="Samples per method and sequence, the same for every method (the whole grid "
    "where a space is smaller); 0 scores the defaults only.",
)
@click.option(
    "--strategy",
    type=click.Choice(["sherlock", "random", "grid"]),
    default="sherlock",
    show_default=True,
    help="How each method's space is explored within the budget.",
)
@click.option(
    "--sweep",
    "sweeps",
    multiple=True,
    help="KEY=V1,V2,...: every dataset once per value of one of its options (e.g. "
    "contrast=0.4,0.7,1.0); repeatable.",
)
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Output folder (default: a new folder under ./spot-results/); rerunning with it "
    "recomputes nothing finished.",
)
@click.option("--seed", default=0, show_default=True, type=int)
@_protocol_option
@_max_size_option("default: each sequence's own (VISO 35, baboons 55)")
@click.option("--jobs", "-j", type=click.IntRange(1, 256), default=1, show_default=True)
@click.option(
    "--executor",
    default=None,
    help="local, process or dask://HOST:PORT (default: local, or process with --jobs > 1).",
)
@_pool_option
@click.option("--json", "as_json", is_flag=True, help="Print study.json.")
def study(
    methods: str,
    datasets: str,
    budget: int,
    strategy: str,
    sweeps: tuple[str, ...],
    out: Path | None,
    seed: int,
    protocol: str,
    max_size: float | None,
    jobs: int,
    executor: str | None,
    pool: int | None,
    as_json: bool,
) -> None:
    """Every method at its defaults and tuned with one budget, with held-out scores."""
    import datetime

    from spot_framework.methods import load_method
    from spot_framework.scoring.detection import parse_protocol
    from spot_framework.tuning.study import check_study_options, run_study

    _check_size_limit(protocol)
    _check_jobs(executor, jobs)
    loaded = [load_method(name) for name in _split_specs(methods)]
    check_study_options(
        loaded, _split_specs(datasets), budget=budget, strategy=strategy, sweeps=sweeps
    )
    if out is None:
        out = Path("spot-results") / ("study-" + datetime.datetime.now().strftime("%Y%m%d-%H%M%S"))
    out.mkdir(parents=True, exist_ok=True)
    with _Progress("study") as bar:
        document = run_study(
            loaded,
            _split_specs(datasets),
            budget=budget,
            strategy=strategy,
            out=out,
            sweeps=sweeps,
            seed=seed,
            protocol=parse_protocol(protocol),
            max_size=max_size,
            executor=executor or ("process" if jobs > 1 else "local"),
            jobs=jobs,
            progress=bar.update,
            pool=_pool(pool),
        )
    if as_json:
        click.echo(strict_json.dumps(document, indent=2))
        return
    _print_study(document)
    click.echo(f"wrote study.json, study.csv and report.md to {out}", err=True)


def _print_study(document: dict[str, Any]) -> None:
    """The study's dataset lines: held-out F1 first, the number a new video gets."""
    from rich.table import Table

    def build(shown: list[str]) -> Any:
        table = Table(title="study (held-out F1: chosen without the sequence's own truth)")
        for name in shown:
            table.add_column(name, justify="left" if name in ("method", "dataset") else "right")
        for line in document["datasets"]:
            values = {
                "method": line["method"],
                "dataset": line["dataset"],
                "held-out F1": _fmt(line["heldout_f1"]),
                "defaults F1": _fmt(line["default_f1"]),
                "tuned F1": _fmt(line["best_f1"]),
                "mAP": _fmt(line["map"]),
                "held-out HOTA": _fmt(line.get("heldout_hota")),
            }
            table.add_row(*(values[name] for name in shown))
        return _keep_numbers_whole(table)

    keys = ["method", "dataset", "held-out F1", "defaults F1", "tuned F1", "mAP", "held-out HOTA"]
    _print_fitted(build, keys, keep=3)


def _refuse_given(names: Sequence[str], applies: str) -> None:
    """A usage error if any of these options was given on the command line (or by its
    environment variable): an option that would be ignored says so, rather than
    leaving the user to believe it took effect."""
    from click.core import ParameterSource

    context = click.get_current_context()
    given = [
        name
        for name in names
        if context.get_parameter_source(name)
        in (ParameterSource.COMMANDLINE, ParameterSource.ENVIRONMENT)
    ]
    if given:
        flags = ", ".join("--" + name.replace("_", "-") for name in given)
        verb = "applies" if len(given) == 1 else "apply"
        raise click.UsageError(f"{flags} {verb} {applies}")


def _check_size_limit(protocol: str) -> None:
    """``--max-size`` is the size limit of ``problem2`` and ``final``; the other
    protocols have none, and would ignore it."""
    if protocol not in ("problem2", "final"):
        _refuse_given(("max_size",), f"to --protocol problem2 or final, not {protocol}")


def _check_jobs(executor: str | None, jobs: int) -> None:
    """``run --executor local`` runs one cell at a time in this process: more jobs would
    be ignored. (tune's ``--jobs`` also sets its batch, which a local run keeps.)"""
    if executor == "local" and jobs > 1:
        raise click.UsageError(
            f"--jobs {jobs} needs --executor process or dask://...: local runs one at a time"
        )


def _print_tune_summary(summary: dict[str, Any]) -> None:
    """One row per sequence (or the table's one row): what was found, and how good."""
    from rich.table import Table

    def cell(value: Any) -> str:
        return "-" if value is None else f"{value:.4g}" if isinstance(value, float) else str(value)

    table = Table(title=f"tune ({summary['strategy']}, {summary['space']} configurations)")
    entries = summary.get("sequences") or {"table": summary}
    columns = ["samples", "pareto_points", "ap", "hypervolume", "adrs"]
    same_as_ap = "sequences" in summary and sorted(summary["objectives"]) == [
        "precision",
        "recall",
    ]  # the area under the front's step curve is the area it dominates from the origin
    if same_as_ap or all(entry.get("hypervolume") is None for entry in entries.values()):
        columns.remove("hypervolume")  # summary.json has both; three objectives: none
    table.add_column("sequence")
    for column in columns:
        table.add_column(column.replace("_", " "), justify="right")
    has_transfer = any("transfer" in e for e in entries.values())
    if has_transfer:
        table.add_column("transferred: on own front / median distance", justify="right")
    for name, entry in entries.items():
        row = [name, *(cell(entry.get(c)) for c in columns)]
        if has_transfer:
            row.append(
                "; ".join(
                    f"{source}: {t['on_own_front']}/{t['configurations']}, "
                    f"{t['median_distance']:.3g}"
                    for source, t in entry.get("transfer", {}).items()
                )
            )
        table.add_row(*row)
    _console().print(_keep_numbers_whole(table))


FRONT_ROWS = 12
"""Configurations of a front printed by ``tune``; the rest are in its ``pareto*.csv``."""


def _print_fronts(summary: dict[str, Any], out: Path) -> None:
    """Each front found: its configurations (knob values) and their objectives, in the
    order of the first objective, best first (what a user picks a setting from)."""
    import csv

    knobs, objectives = summary.get("knobs", []), summary["objectives"]
    first, direction = next(iter(objectives.items()))
    files = (
        {name: out / f"pareto-{name}.csv" for name in summary["sequences"]}
        if "sequences" in summary
        else {"table": out / "pareto.csv"}
    )
    for name, path in files.items():
        if not path.is_file():
            continue
        with open(path, newline="", encoding="utf-8") as handle:
            rows = list(csv.DictReader(handle))
        rows.sort(key=lambda row: _number(row[first]), reverse=direction == "max")
        title = f"Pareto front of {name}: {len(rows)} configuration" + "s" * (len(rows) != 1)
        header = {k: k for k in knobs}
        fields = [k.rpartition(".")[2] for k in knobs]
        if len(set(fields)) == len(fields):  # too wide with kind.field: the fields alone
            full = _keep_numbers_whole(_front_table(title, knobs, header, objectives, rows))
            if _narrowest(full) > _console().width:
                header = dict(zip(knobs, fields, strict=True))

        def build(
            shown: list[str],
            rows: list[dict[str, str]] = rows,
            path: Path = path,
            title: str = title,
            header: dict[str, str] = header,
        ) -> Any:
            table = _front_table(title, [k for k in knobs if k in shown], header, objectives, rows)
            if len(rows) > FRONT_ROWS:
                table.caption = f"{len(rows) - FRONT_ROWS} more in {path}"
            return table

        # the objectives always; on a narrow terminal the last knobs are left out
        _print_fitted(build, [*objectives, *knobs], keep=len(objectives))


def _front_table(
    title: str,
    knobs: list[str],
    header: dict[str, str],
    objectives: Mapping[str, str],
    rows: list[dict[str, str]],
) -> Any:
    from rich.table import Table

    table = Table(title=title, title_justify="left")
    for column in knobs:
        table.add_column(header[column], justify="right")
    for column in objectives:
        table.add_column(column, justify="right")
    for row in rows[:FRONT_ROWS]:
        values = [row.get(k, "") for k in knobs]
        table.add_row(*values, *(f"{_number(row[o]):.4g}" for o in objectives))
    return table


def _number(text: str) -> float:
    """A CSV field as a number; an empty one (a configuration whose run died has no
    cost) is NaN, not a ValueError."""
    return float(text) if text.strip() else math.nan


class Terminated(KeyboardInterrupt):
    """SIGTERM (what ``timeout`` and schedulers send): handled as Ctrl-C is, exit 143."""


def _terminate(signum: int, frame: Any) -> None:
    raise Terminated()


def _interrupt_code(error: KeyboardInterrupt) -> int:
    return 143 if isinstance(error, Terminated) else 130


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``spot-bench``: user errors as one line, exit code 2."""
    import signal
    import threading
    import warnings

    shown = warnings.showwarning
    show_each_warning_once()
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if in_main else None
    try:
        _main(argv)
    finally:  # a caller in the same process gets its own way of showing warnings back
        warnings.showwarning = shown
        if in_main:
            signal.signal(signal.SIGTERM, previous)


def _main(argv: Sequence[str] | None) -> None:
    try:
        cli.main(args=list(argv) if argv is not None else None, standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    except click.ClickException as error:
        error.show()
        sys.exit(error.exit_code)
    except SpotError as error:
        click.echo(f"error: {error}", err=True)
        sys.exit(error.exit_code)
    except KeyboardInterrupt as error:
        click.echo("interrupted", err=True)
        sys.exit(_interrupt_code(error))
    except Exception as error:  # a bug, or bad input no check caught: one line, exit 1
        import os

        if os.environ.get("SPOT_FRAMEWORK_TRACEBACK"):
            raise
        where = ""
        trace = error.__traceback__
        while trace is not None and trace.tb_next is not None:
            trace = trace.tb_next
        if trace is not None:
            where = f" (at {trace.tb_frame.f_code.co_filename}:{trace.tb_lineno})"
        click.echo(
            f"error: {type(error).__name__}: {error}{where}\n"
            "this is not a usage error; set SPOT_FRAMEWORK_TRACEBACK=1 for the traceback",
            err=True,
        )
        sys.exit(1)


if __name__ == "__main__":
    main()
