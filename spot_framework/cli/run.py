"""``spot-bench run`` and ``spot-bench report``."""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import click

from spot_framework.cli.display import print_fitted, terminal
from spot_framework.cli.options import (
    check_jobs,
    check_size_limit,
    datasets_option,
    default_out,
    executor_option,
    jobs_option,
    max_size_option,
    methods_option,
    mot_threshold_option,
    protocol_option,
    split_specs,
    timeout_option,
)
from spot_framework.cli.signals import interrupt_code
from spot_framework.errors import ExitCode


@click.command()
@methods_option
@datasets_option
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Output folder (default: a new folder under ./spot-results/). Rerunning "
    "with the same folder skips finished cells.",
)
@protocol_option
@max_size_option("default: each sequence's own (VISO 35, baboons 55)")
@mot_threshold_option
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
@click.option(
    "--preview",
    is_flag=True,
    help="Write an annotated MP4 per cell (H.264 with the 'preview' extra, else VP9).",
)
@jobs_option("Cells run")
@executor_option()
@click.option(
    "--threads",
    type=click.IntRange(1, 256),
    default=None,
    help="OpenCV threads per cell (default: all cores with one job, 1 per parallel job).",
)
@timeout_option("a cell (it is then failed)")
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
    cell_timeout: float | None,
    force: bool,
    as_json: bool,
) -> None:
    """Run methods on datasets, score every method x sequence cell, write a report."""
    from spot_framework.jobs import Execution

    check_size_limit(protocol)
    check_jobs(executor, jobs)
    execution = Execution.from_cli(executor, jobs, threads, cell_timeout)
    from spot_framework._pool import start_workers_early

    start_workers_early(execution.executor, jobs)  # its imports overlap with ours
    from spot_framework import runner
    from spot_framework.methods import load_method
    from spot_framework.results import aggregate
    from spot_framework.scoring.settings import Scoring

    scoring = Scoring.parse(protocol, max_size, mot_threshold)
    resolved = [(name, load_method(name)) for name in split_specs(methods)]
    out = out or default_out()
    outputs = runner.Outputs(record, preview, record_format, record_quality)
    with ProgressDisplay(quiet=as_json) as display:
        outcome = runner.run(
            resolved,
            split_specs(datasets),
            out=out,
            scoring=scoring,
            execution=execution,
            outputs=outputs,
            force=force,
            events=display.events,
        )
    rows, planned = outcome.rows, len(outcome.cells)
    if outcome.stopped is not None:
        click.echo(
            f"the run stopped: {len(rows)} of {planned} cells finished, their results "
            f"are in {out}; rerun with --out {out} to resume",
            err=True,
        )
        raise outcome.stopped
    if as_json:
        # the same document as results.json: meta, cells and aggregates
        click.echo((out / "results.json").read_text(encoding="utf-8"))
    else:
        print_summary(aggregate(rows), scoring.protocol)
        click.echo(f"results, tracks, report.md and report.html in {out}", err=True)
    if outcome.interrupted is not None:
        click.echo(
            f"interrupted: {len(rows)} of {planned} cells finished; rerun with "
            f"--out {out} to resume",
            err=True,
        )
        sys.exit(interrupt_code(outcome.interrupted))
    for row in outcome.failed:
        click.echo(
            f"error: {row['method']} on {row['sequence']} failed: {row.get('error')}", err=True
        )
    if outcome.failed:
        sys.exit(ExitCode.FAILED)


class ProgressDisplay:
    """A run's progress on standard error: the cells done, and a bar per running cell
    with its frames per second (nothing with ``quiet``)."""

    def __init__(self, *, quiet: bool) -> None:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
        )

        from spot_framework.runner import RunEvents

        self.progress = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[note]}"),
            TimeElapsedColumn(),
            console=terminal(stderr=True),
            transient=True,
            disable=quiet,
        )
        self.overall: Any = None
        self.tasks: dict[str, Any] = {}
        self.started: dict[str, float] = {}
        self.events = RunEvents(
            on_plan=self.plan,
            on_cell_start=self.start,
            on_frame=self.frame,
            on_cell_done=self.finish,
        )

    def __enter__(self) -> ProgressDisplay:
        self.progress.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.progress.__exit__(*exc)

    def plan(self, cells: int) -> None:
        self.overall = self.progress.add_task("cells", total=cells, note="")

    def start(self, cell: Any) -> None:
        import time

        if cell.key in self.tasks:  # started again: its pool broke under it
            self.progress.remove_task(self.tasks.pop(cell.key))
        self.started[cell.key] = time.perf_counter()
        self.tasks[cell.key] = self.progress.add_task(
            f"  {cell.label} on {cell.sequence}", total=None, note=""
        )

    def frame(self, key: str, done: int, total: int) -> None:
        import time

        if key in self.tasks:
            elapsed = time.perf_counter() - self.started[key]
            self.progress.update(
                self.tasks[key],
                completed=done,
                total=total,
                note=f"{done / elapsed:.1f} fps" if elapsed > 0 else "",
            )

    def finish(self, cell: Any, row: Mapping[str, Any], skipped: bool) -> None:
        if cell.key in self.tasks:
            self.progress.remove_task(self.tasks.pop(cell.key))
        note = "skipped (finished before)" if skipped else f"{row['method']} done"
        if self.overall is not None:
            self.progress.update(self.overall, advance=1, note=note)


def print_summary(aggregates: Sequence[Mapping[str, Any]], protocol: str) -> None:
    from rich.table import Table

    from spot_framework.scoring.families import metric_table

    # most wanted first: on a narrow terminal the last ones are left out
    metrics = {m.name: m for m in metric_table().present("summary", aggregates)}
    # fps measured under different conditions (a resumed run's cells) are not ranked
    comparable = len({a.get("timing") for a in aggregates if a.get("fps") is not None}) <= 1

    def best_of(key: str) -> Any:
        values = [a.get(key) for a in aggregates if isinstance(a.get(key), float)]
        if (key == "fps" and not comparable) or (len(values) > 1 and len(set(values)) == 1):
            return None  # nothing to tell apart: every method ties (say, a too-short sequence)
        return metrics[key].best(values)

    best = {key: best_of(key) for key in metrics}
    from spot_framework.results import scoring_label

    labels = sorted({scoring_label(a) for a in aggregates}) or [protocol]

    def text(a: Mapping[str, Any], key: str) -> str:
        value = a.get(key)
        shown = metrics[key].text(value)
        return f"[bold green]{shown}*[/]" if shown != "-" and value == best[key] else shown

    headers = {key: metric.label for key, metric in metrics.items()}

    def build(shown: list[str]) -> Any:
        table = Table(
            title=f"method x dataset (scoring {'; '.join(labels)}; * best in column)",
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

    print_fitted(build, list(metrics), keep=3)  # F1, P and R always
    from spot_framework.results import rankings_disagree

    for note in rankings_disagree(aggregates):
        click.echo(f"note: {note}", err=True)


def stale_results(run: Path) -> str | None:
    """Why ``run``'s results.json must be rebuilt from its cells, or ``None``: it is
    missing, or a cell was written after it (a later run on the folder was killed
    before it wrote its own)."""
    cells = sorted((run / "cells").glob("*.json")) if (run / "cells").is_dir() else []
    if not cells:
        return None
    results = run / "results.json"
    if not results.is_file():
        return "no results.json"
    written = results.stat().st_mtime_ns
    newer = sum(1 for cell in cells if cell.stat().st_mtime_ns > written)
    return f"{newer} cells are newer than results.json" if newer else None


@click.command()
@click.argument("runs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Where to write the merged report (default: the first run's folder).",
)
def report(runs: tuple[Path, ...], out: Path | None) -> None:
    """Rebuild report.md and report.html from finished runs, merging several into one
    comparison (or a study folder's report from its study.json)."""
    from spot_framework.report import load_run, merge_runs, write_report
    from spot_framework.results import aggregate, read_cells, write_results

    studies = [r for r in runs if (r / "study.json").is_file()]
    if studies:
        from spot_framework.tuning.study_report import load_study, write_study

        if len(studies) != len(runs) or out is not None:
            raise click.UsageError("a study folder is rebuilt alone, in place (no --out)")
        for folder in studies:
            write_study(folder, load_study(folder))
            click.echo(f"wrote {folder / 'report.md'}")
        return
    for run in runs:  # a run killed before it wrote results.json: rebuilt from its cells
        why = stale_results(run)
        if why is not None:
            rows = read_cells(run, newest_only=True)
            meta = {"rebuilt_from": "cells/"}
            if (run / "results.json").is_file():
                kept = load_run(run).get("meta", {})
                kept.pop("incomplete", None)  # an interim file's: the cells now say it
                meta = {**kept, **meta}
            write_results(run, rows, meta=meta)
            click.echo(f"{run}: {why}; rebuilt it from {len(rows)} cells", err=True)
    documents = [load_run(r) for r in runs]
    cells = merge_runs(documents, [str(r) for r in runs])
    target = out or runs[0]
    path = write_report(
        target,
        cells,
        aggregate(cells),
        title="spot-bench comparison" if len(runs) > 1 else "spot-bench results",
        sources=[str(r) for r in runs] if len(runs) > 1 else None,
    )
    click.echo(f"wrote {path}")
