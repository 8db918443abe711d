"""``spot-bench dataset``: make synthetic sequences, print statistics."""

from __future__ import annotations

from pathlib import Path

import click

from spot_framework import strict_json
from spot_framework.cli.display import terminal


@click.group()
def dataset() -> None:
    """Make synthetic sequences in VISO's layout; print dataset statistics."""


MADE_MARKER = ".spot-dataset"
"""The file ``dataset make`` leaves in its ``--out``: ``--force`` replaces only a folder
holding it."""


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

    from spot_framework.datasets.opening import open_dataset
    from spot_framework.datasets.stats import export_viso
    from spot_framework.files import atomic_write
    from spot_framework.specs import split_method

    kind, options = split_method(preset)  # NAME[:options], as a method spec splits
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
        if not (out / MADE_MARKER).is_file():
            raise click.UsageError(
                f"--out {out} is not empty and was not made by 'spot-bench dataset make' "
                f"(no {MADE_MARKER} in it): --force replaces only such a folder"
            )
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / MADE_MARKER, f"made by spot-bench dataset make {preset}\n")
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
    from spot_framework.datasets.opening import open_dataset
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
    scored = any(row["scored"] for row in rows)  # which frames count, where not all
    for header in (
        "sequence",
        "frames",
        "size",
        "tracks",
        "boxes",
        "per frame",
        "mean w x h",
        "luminance",
        *(("scored",) if scored else ()),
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
            *((str(row["scored"] or "every frame"),) if scored else ()),
        )
    terminal().print(table)
