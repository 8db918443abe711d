"""``spot-bench tune`` (a method's design space, scored on datasets) and ``spot-bench
tune-table`` (a table of precomputed samples): the two explorations and their display."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import click

from spot_framework import strict_json
from spot_framework.cli.display import (
    ProgressLine,
    keep_numbers_whole,
    narrowest,
    number,
    print_fitted,
    terminal,
)
from spot_framework.cli.options import (
    DEFAULT_DATASETS,
    check_size_limit,
    default_out,
    executor_option,
    jobs_option,
    max_size_option,
    pool_option,
    pool_value,
    protocol_option,
    refuse_given,
    split_specs,
    timeout_option,
)
from spot_framework.jobs import Execution
from spot_framework.specs import split_names

# the options both tunes take: how the space is explored, and where it is written
_EXPLORER_OPTIONS = [
    click.option(
        "--strategy",
        type=click.Choice(["grid", "random", "sherlock"]),
        default="grid",
        show_default=True,
        help="Exhaustive grid (shared work), random, or active learning.",
    ),
    click.option("--budget", default=None, help="Samples, N or P% of the space (default: all)."),
    click.option(
        "--out",
        "out",
        type=click.Path(file_okay=False, path_type=Path),
        default=None,
        help="Output folder; rerunning with it never recomputes a sample.",
    ),
    click.option("--seed", default=0, show_default=True, type=click.IntRange(0, 2**32 - 1)),
    click.option(
        "--surrogate",
        default=None,
        help="sherlock's surrogate model: rbf+rf (default), auto (rbf alone for an "
        "objective it predicts well, else rbf+rf), rf, et, rbf, gp or ensemble; or one per "
        "objective, comma-separated, in the order of the objectives (e.g. rbf,rbf+rf).",
    ),
    click.option(
        "--patience",
        type=click.IntRange(1, None),
        default=None,
        help="sherlock: stop after this many samples in a row that did not enter the front.",
    ),
    click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON."),
]


def _with(options: list[Any]) -> Callable[[Any], Any]:
    """A decorator adding ``options`` to a command, in their order."""

    def decorate(command: Any) -> Any:
        for option in reversed(options):
            command = option(command)
        return command

    return decorate


def _sherlock_only(strategy: str, names: tuple[str, ...]) -> None:
    if strategy != "sherlock":
        refuse_given(names, f"to --strategy sherlock, not {strategy}")


def _moved_table(context: click.Context, parameter: click.Parameter, value: Any) -> None:
    """The table's tune and its options moved to ``tune-table``: say so (exit 2)."""
    if value is not None:
        table = value if parameter.name == "table" else "TABLE"
        raise click.UsageError(
            f"--{parameter.name} belongs to the design-space table's tune, its own command: "
            f"spot-bench tune-table {table} --minimise COLUMNS (and/or --maximise COLUMNS)",
            ctx=context,
        )


_MOVED_TABLE_OPTIONS = [
    click.option(
        f"--{name}",
        default=None,
        hidden=True,
        expose_value=False,
        callback=_moved_table,
        help="Moved: spot-bench tune-table.",
    )
    for name in ("table", "knobs", "minimise", "maximise")
]


@click.command()
@click.option("--method", "method_name", required=True, help="Method whose [space] to explore.")
@click.option(
    "--space",
    "space",
    default=None,
    help="Explore the method's named space instead ([spaces.NAME], e.g. spot's 'thesis').",
)
@click.option(
    "--datasets", "-d", default=DEFAULT_DATASETS, show_default=True, help="Dataset specs."
)
@_with(_EXPLORER_OPTIONS)
@protocol_option
@max_size_option("default: each sequence's own (VISO 35, baboons 55)")
@click.option(
    "--objectives",
    default="precision,recall",
    show_default=True,
    help="Objectives (precision, recall, f1, tp: maximised; fp, fn, seconds: minimised). "
    "sherlock takes two or three.",
)
@click.option(
    "--reference",
    type=click.Path(path_type=Path),
    default=None,
    help="A CSV of a reference front (objective columns, optional 'sequence'); "
    "summary.json gets the ADRS to it.",
)
@click.option(
    "--transfer",
    type=click.Path(path_type=Path),
    default=None,
    help="An earlier run's samples.csv; its sequences' Pareto configurations are scored "
    "here against each sequence's own front.",
)
@jobs_option("Batches of configurations scored")
@executor_option("")
@click.option(
    "--batch",
    type=click.IntRange(1, 256),
    default=None,
    help="sherlock: configurations proposed per step and scored together (default: "
    "--jobs). The samples depend on it, not on the executor.",
)
@pool_option
@timeout_option(
    "a batch of configurations scored together (then each alone; one past them alone "
    "is scored as a run that produced nothing)"
)
@_with(_MOVED_TABLE_OPTIONS)
def tune(
    method_name: str,
    space: str | None,
    datasets: str,
    strategy: str,
    budget: str | None,
    out: Path | None,
    seed: int,
    surrogate: str | None,
    patience: int | None,
    as_json: bool,
    protocol: str,
    max_size: float | None,
    objectives: str,
    reference: Path | None,
    transfer: Path | None,
    jobs: int,
    executor: str | None,
    batch: int | None,
    pool: int | None,
    cell_timeout: float | None,
) -> None:
    """Explore a method's design space for the Pareto front of precision and recall."""
    _sherlock_only(strategy, ("surrogate", "patience", "batch", "pool"))
    check_size_limit(protocol)
    from spot_framework._pool import start_workers_early

    start_workers_early(executor, jobs)  # its imports overlap with ours

    from spot_framework.methods import load_method
    from spot_framework.scoring.detection import parse_protocol
    from spot_framework.scoring.settings import Scoring
    from spot_framework.tuning.log import parse_objectives
    from spot_framework.tuning.settings import ExplorerSettings, TuneTargets
    from spot_framework.tuning.tune import tune_method

    out = out or default_out("tune-")
    method = load_method(method_name)
    if space is not None:
        method = method.with_space(space)
    with ProgressLine("samples") as bar, _resume_hint(out):
        summary = tune_method(
            method,
            split_specs(datasets),
            out=out,
            progress=bar.update,
            explorer=ExplorerSettings(
                strategy=strategy,
                budget=budget,
                seed=seed,
                surrogate=surrogate,
                patience=patience,
                batch=batch,
                pool=pool_value(pool),
            ),
            targets=TuneTargets(
                objectives=tuple(parse_objectives(objectives)),
                reference=reference,
                transfer=transfer,
            ),
            scoring=Scoring(protocol=parse_protocol(protocol), max_size=max_size),
            execution=Execution.from_cli(executor, jobs, None, cell_timeout),
        )
    _show(summary, out, as_json)


@click.command("tune-table")
@click.argument("table", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--knobs",
    default="knob_*",
    show_default=True,
    help="The knob columns (comma-separated glob patterns).",
)
@click.option("--minimise", default="", help="Objective columns to minimise.")
@click.option("--maximise", default="", help="Objective columns to maximise.")
@_with(_EXPLORER_OPTIONS)
def tune_table_command(
    table: Path,
    knobs: str,
    minimise: str,
    maximise: str,
    strategy: str,
    budget: str | None,
    out: Path | None,
    seed: int,
    surrogate: str | None,
    patience: int | None,
    as_json: bool,
) -> None:
    """Explore a CSV of precomputed samples (a design-space table) for its Pareto front."""
    _sherlock_only(strategy, ("surrogate", "patience"))
    lower, upper = split_names(minimise), split_names(maximise)
    if not lower and not upper:
        raise click.UsageError("give the objective columns: --minimise and/or --maximise")
    from spot_framework.tuning.settings import ExplorerSettings
    from spot_framework.tuning.table import tune_table

    out = out or default_out("tune-")
    out.mkdir(parents=True, exist_ok=True)
    summary = tune_table(
        table,
        knobs=knobs,
        minimise=lower,
        maximise=upper,
        out=out,
        explorer=ExplorerSettings(
            strategy=strategy, budget=budget, seed=seed, surrogate=surrogate, patience=patience
        ),
    )
    _show(summary, out, as_json)


def _show(summary: dict[str, Any], out: Path, as_json: bool) -> None:
    """A tune's summary: as JSON, or its table, fronts and best configuration."""
    if as_json:
        click.echo(strict_json.dumps(summary, indent=2))
        return
    _print_tune_summary(summary)
    _print_fronts(summary, out)
    _print_best(summary)
    click.echo(f"wrote samples.csv, pareto*.csv and summary.json to {out}", err=True)


@contextlib.contextmanager
def _resume_hint(out: Path) -> Iterator[None]:
    """On an interrupt (Ctrl-C, SIGTERM): where the samples are, and how to go on."""
    try:
        yield
    except KeyboardInterrupt:
        click.echo(
            f"the samples scored so far are in {out}; rerun the same command with --out "
            f"{out} to go on from them (none is computed twice)",
            err=True,
        )
        raise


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
    terminal().print(keep_numbers_whole(table))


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
        rows.sort(key=lambda row: number(row[first]), reverse=direction == "max")
        title = f"Pareto front of {name}: {len(rows)} configuration" + "s" * (len(rows) != 1)
        header = {k: k for k in knobs}
        fields = [k.rpartition(".")[2] for k in knobs]
        if len(set(fields)) == len(fields):  # too wide with kind.field: the fields alone
            full = keep_numbers_whole(_front_table(title, knobs, header, objectives, rows))
            if narrowest(full) > terminal().width:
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
        print_fitted(build, [*objectives, *knobs], keep=len(objectives))


def _print_best(summary: dict[str, Any]) -> None:
    """Per sequence: the defaults' F1 beside the best found, the best as an override to
    paste into ``--methods``, and a warning for each of its knobs at its range's edge."""
    method = summary.get("method")
    for name, entry in summary.get("sequences", {}).items():
        best = entry.get("best_f1_configuration")
        if not best:
            continue
        override = ",".join(f"{key}={value}" for key, value in best.items())
        line = f"{name}: best F1 {entry['best_f1']:.3f}"
        defaults = entry.get("defaults")
        if defaults is not None:
            where = "" if defaults.get("in_space", True) else ", outside the space"
            line += (
                f"; the defaults' {defaults['f1']:.3f} (P {defaults['precision']:.3f}, "
                f"R {defaults['recall']:.3f}{where})"
            )
        # the override on a line of its own: one piece to paste, whatever its length
        click.echo(f"{line}; as --methods:\n  '{method}:{override}'")
        for knob in entry.get("at_edge", []):
            click.echo(
                f"warning: {name}: the best F1's {knob} = {best[knob]} is at the edge of its "
                "range in the [space]: the optimum may lie beyond it",
                err=True,
            )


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
        table.add_row(*values, *(f"{number(row[o]):.4g}" for o in objectives))
    return table
