"""The ``spot-bench`` command line.

Errors that are the user's (a bad name, path or value) are printed as one sentence,
without a traceback, and exit with 2; other failures exit with 1.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Sequence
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


def _reserved(name: str, issue: str) -> None:
    @cli.command(name, context_settings={"ignore_unknown_options": True})
    @click.argument("args", nargs=-1, type=click.UNPROCESSED)
    def command(args: Sequence[str]) -> None:
        raise click.UsageError(f"'spot-bench {name}' is not available yet ({issue}).")

    command.help = f"(Reserved) {issue}."


_reserved("evaluate", "scoring of MOTChallenge result files")
_reserved("dataset", "dataset export and statistics")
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
