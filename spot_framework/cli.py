"""The ``spot-bench`` command line.

Errors that are the user's (a bad name, path or value) are printed as one sentence,
without a traceback, and exit with 2; other failures exit with 1.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import click

from spot_framework.errors import SpotError

F = TypeVar("F", bound=Callable[..., Any])


def _console(stderr: bool = False) -> Any:
    from rich.console import Console

    return Console(stderr=stderr, highlight=False)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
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
    methods = [
        {
            "name": m.name,
            "plugin": m.plugin,
            "description": m.spec.description,
            "stages": {k: s.use for k, s in m.spec.stages.items()},
            "space": list(m.spec.space),
            "source": str(m.source) if m.source else None,
        }
        for m in sorted(catalogue.methods.values(), key=lambda m: m.name)
    ]
    datasets = [
        {"kind": d.kind, "plugin": d.plugin, "description": d.description}
        for d in sorted(catalogue.datasets.values(), key=lambda d: d.kind)
    ]
    plugins = [
        {"name": p.name, "source": p.source, "hooks": p.hooks} for p in catalogue.plugins.values()
    ]
    broken = [{"name": name, "error": error} for name, error in catalogue.broken.items()]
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
        click.echo(json.dumps(document, indent=2, default=str))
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
    for column in ("name", "plugin", "description"):
        table.add_column(column)
    for item in document["methods"]:
        table.add_row(item["name"], item["plugin"], item["description"])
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


@cli.command()
@click.option(
    "--methods",
    "-m",
    required=True,
    help="Comma-separated method names, .toml paths or NAME:kind.field=value overrides.",
)
@click.option(
    "--datasets",
    "-d",
    default=DEFAULT_DATASETS,
    show_default=True,
    help="Comma-separated dataset specs, KIND[:ARGUMENT][:key=value,...].",
)
@click.option(
    "--protocol",
    default="final",
    show_default=True,
    type=click.Choice(["final", "problem1", "problem2"]),
    help="Detection scoring protocol (thesis Section 3.4.2.1).",
)
@click.option("--json", "as_json", is_flag=True, help="Print the results as JSON.")
def run(methods: str, datasets: str, protocol: str, as_json: bool) -> None:
    """Run methods on datasets and score every method x sequence cell."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    from spot_framework.bench import run_cell
    from spot_framework.datasets.base import open_dataset
    from spot_framework.methods import load_method
    from spot_framework.scoring.detection import parse_protocol

    resolved = [(name, load_method(name)) for name in _split_specs(methods)]
    opened = [(spec, open_dataset(spec)) for spec in _split_specs(datasets)]
    chosen = parse_protocol(protocol)
    results = []
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[fps]}"),
        console=_console(stderr=True),
        transient=True,
        disable=as_json,
    ) as progress:
        for spec, dataset in opened:
            for sequence in dataset.sequences():
                for label, method in resolved:
                    task = progress.add_task(
                        f"{label} on {sequence.name}", total=sequence.num_frames, fps=""
                    )

                    def advance(_index: int, task: Any = task) -> None:
                        progress.advance(task)

                    cell = run_cell(
                        method,
                        sequence,
                        dataset=spec,
                        protocol=chosen,
                        on_frame=advance,
                        label=label,
                    )
                    progress.update(task, fps=f"{cell.fps:.1f} fps")
                    progress.remove_task(task)
                    results.append(cell)
    if as_json:
        click.echo(json.dumps([r.as_row() for r in results], indent=2))
    else:
        _print_results(results, chosen)
    if any(r.status != "ok" for r in results):
        for r in results:
            if r.error:
                click.echo(f"error: {r.method} on {r.sequence} failed: {r.error}", err=True)
        sys.exit(1)


def _split_specs(text: str) -> list[str]:
    """Split a comma-separated list whose items may carry ``:k.f=v,k.f=v`` overrides."""
    import re

    parts = re.split(r",(?![a-z_]+\.[a-z_]+=)(?![a-z_]+=)", text)
    return [p.strip() for p in parts if p.strip()]


def _print_results(results: list[Any], protocol: str) -> None:
    from rich.table import Table

    table = Table(title=f"results (protocol: {protocol})", title_justify="left")
    for column in ("method", "dataset", "sequence", "frames", "P", "R", "F1", "fps", "status"):
        numeric = column in ("frames", "P", "R", "F1", "fps")
        table.add_column(column, justify="right" if numeric else "left", overflow="fold")
    best = max((r.f1 for r in results if r.status == "ok"), default=None)
    for r in results:
        f1 = f"{r.f1:.3f}"
        if best is not None and r.f1 == best:
            f1 = f"[bold green]{f1}*[/]"
        table.add_row(
            r.method,
            r.dataset,
            r.sequence,
            str(r.frames),
            f"{r.precision:.3f}",
            f"{r.recall:.3f}",
            f1,
            f"{r.fps:.1f}",
            r.status,
        )
    _console().print(table)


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
def dataset_make(preset: str, out: Path, quality: int) -> None:
    """Write a synthetic scene (viso or baboon, with options: viso:frames=60,seed=2)."""
    from spot_framework.datasets.base import open_dataset
    from spot_framework.datasets.stats import export_viso

    kind, _, options = preset.partition(":")
    if kind in ("viso", "baboon"):
        kind = f"synthetic-{kind}"
    if not kind.startswith("synthetic-"):
        raise click.UsageError(f"PRESET must be viso or baboon (with options), got {preset!r}")
    spec = f"{kind}:{options}" if options else kind
    sequences = list(open_dataset(spec).sequences())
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
        click.echo(json.dumps(rows, indent=2))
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
@click.option("--gt", "gt", required=True, type=click.Path(path_type=Path),
              help="Ground truth: a gt.txt, a sequence folder, or a folder of sequences.")
@click.option("--pred", "pred", required=True, type=click.Path(path_type=Path),
              help="Predictions: a result file, or a folder of SEQ.txt files.")
@click.option("--protocol", default="final", show_default=True,
              help="final, problem1, problem2, iou:T or distance:D.")
@click.option("--max-size", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Largest detection width/height counted (problem2, final).")
@click.option("--mot-threshold", default="any", show_default=True,
              help="IoU for a MOT match: 'any' overlap (VISO) or e.g. 0.5 (MOTChallenge).")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def evaluate(gt: Path, pred: Path, protocol: str, max_size: float | None,
             mot_threshold: str, as_json: bool) -> None:
    """Score MOTChallenge result files (ours or anyone's) against ground truth."""
    from spot_framework.scoring.detection import parse_protocol
    from spot_framework.scoring.evaluate import evaluate as run_evaluation
    from spot_framework.scoring.sequence import parse_mot_threshold

    report = run_evaluation(gt, pred, protocol=parse_protocol(protocol), max_size=max_size,
                            mot_threshold=parse_mot_threshold(mot_threshold))
    if as_json:
        click.echo(json.dumps(report, indent=2, default=float))
        return
    from rich.table import Table

    table = Table(title=f"protocol {protocol}, max size {max_size}, MOT threshold "
                        f"{mot_threshold}", title_justify="left")
    table.add_column("sequence", overflow="fold")
    shown = ("tp", "fp", "fn", "precision", "recall", "f1", "mota", "idf1", "idsw", "hota")
    for key in shown:
        table.add_column(key, justify="right")
    rows = list(report["sequences"].items()) + [("combined", report["combined"])]
    for name, row in rows:
        table.add_row(name, *(_fmt(row.get(k)) for k in shown))
    _console().print(table)


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value)


def _reserved(name: str, issue: str) -> None:
    @cli.command(name, context_settings={"ignore_unknown_options": True})
    @click.argument("args", nargs=-1, type=click.UNPROCESSED)
    def command(args: Sequence[str]) -> None:
        raise click.UsageError(f"'spot-bench {name}' is not available yet ({issue}).")

    command.help = f"(Reserved) {issue}."


_reserved("tune", "design-space exploration")


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``spot-bench``: user errors as one line, exit code 2."""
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
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
