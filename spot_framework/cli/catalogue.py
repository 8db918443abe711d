"""``spot-bench version`` and ``spot-bench list``: what is installed."""

from __future__ import annotations

import math
from typing import Any

import click

from spot_framework import strict_json
from spot_framework.cli.display import terminal


@click.command()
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
                # the values that follow a dataset's object_size, and the size they are for
                "scale": spec.scale.model_dump() if spec.scale is not None else None,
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


@click.command("list")
@click.option("--verbose", "-v", is_flag=True, help="Show each stage's config fields.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON document.")
def list_command(verbose: bool, as_json: bool) -> None:
    """List the installed plugins: stages by kind, methods, datasets, broken plugins."""
    document = _catalogue_document(verbose)
    if as_json:
        click.echo(strict_json.dumps(document, indent=2, default=str))
        return
    from rich.table import Table

    console = terminal()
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
    for column in (*columns, "scaled to object_size", "identity stages") if verbose else columns:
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
            scale = item["scale"]
            row.append(
                f"{', '.join([*scale['lengths'], *scale['areas']])} (for {scale['reference']:g} px)"
                if scale
                else "-"
            )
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
