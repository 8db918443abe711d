"""``spot-bench evaluate``: score result files from any tool."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from spot_framework import strict_json
from spot_framework.cli.display import fmt, print_fitted
from spot_framework.cli.options import (
    check_size_limit,
    max_size_option,
    mot_threshold_option,
    protocol_option,
)


@click.command()
@click.option(
    "--gt",
    "gt",
    required=True,
    type=click.Path(path_type=Path),
    help="Ground truth: a gt.txt, a sequence folder, or a folder of sequences (every "
    "box counted, as run counts mot:PATH); or a dataset spec (viso:ROOT, "
    "synthetic-viso:frames=60) to score each sequence as run does; or cdnet:ROOT to "
    "score masks.",
)
@click.option(
    "--pred",
    "pred",
    required=True,
    type=click.Path(path_type=Path),
    help="Predictions: a result file, or a folder of SEQ.txt files; with cdnet: ground "
    "truth, a results folder of masks (CATEGORY/VIDEO/bin000001.png ...).",
)
@protocol_option
@max_size_option("default: as run, each sequence's own (a dataset spec's; none for a plain path)")
@mot_threshold_option
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
def evaluate(
    gt: Path, pred: Path, protocol: str, max_size: float | None, mot_threshold: str, as_json: bool
) -> None:
    """Score MOTChallenge result files (ours or anyone's) against ground truth, or
    foreground masks against CDnet's pixel labels."""
    if str(gt).startswith("cdnet:"):
        _evaluate_masks(str(gt), pred, as_json)
        return
    check_size_limit(protocol)
    from spot_framework.evaluation.boxes import evaluate as run_evaluation
    from spot_framework.evaluation.boxes import evaluate_dataset
    from spot_framework.scoring.detection import parse_protocol
    from spot_framework.scoring.sequence import parse_mot_threshold

    settings: dict[str, Any] = {
        "protocol": parse_protocol(protocol),
        "max_size": max_size,
        "mot_threshold": parse_mot_threshold(mot_threshold),
    }
    if ":" in str(gt) and not gt.exists():  # a dataset spec, scored as run scores it
        report = evaluate_dataset(str(gt), pred, **settings)
    else:
        report = run_evaluation(gt, pred, **settings)
    if as_json:
        click.echo(strict_json.dumps(report, indent=2))
        return
    from spot_framework.scoring.families import metric_table

    rows = list(report["sequences"].items()) + [("combined", report["combined"])]
    keys = [m.name for m in metric_table().present("evaluate", [r for _, r in rows])]
    size = "each sequence's own" if max_size is None and ":" in str(gt) else max_size
    size = "none" if size is None else size
    title = f"protocol {protocol}, max size {size}, MOT threshold {mot_threshold}"
    _print_rows(title, "sequence", rows, keys, keep=6)


def _print_rows(
    title: str, first: str, rows: list[tuple[str, Any]], keys: list[str], *, keep: int
) -> None:
    """A table of named rows of scores, the last keys left out on a narrow terminal."""
    from rich.table import Table

    def build(shown: list[str]) -> Any:
        table = Table(title=title, title_justify="left")
        table.add_column(first, overflow="fold", min_width=12)
        for key in shown:
            table.add_column(key, justify="right")
        for name, row in rows:
            table.add_row(name, *(fmt(row.get(k)) for k in shown))
        return table

    print_fitted(build, keys, keep=keep)


def _evaluate_masks(spec: str, pred: Path, as_json: bool) -> None:
    """CDnet's pixel-level figures of a results folder of masks."""
    from spot_framework.evaluation.masks import evaluate_masks

    report = evaluate_masks(spec, pred)
    if as_json:
        click.echo(strict_json.dumps(report, indent=2))
        return
    rows = [(f"{v['category']}/{name}", v) for name, v in report["videos"].items()]
    rows += [(f"{name} (mean)", figures) for name, figures in report["categories"].items()]
    rows.append(("overall (mean of categories)", report["overall"]))

    keys = ["f_measure", "precision", "re", "pwc", "sp", "fpr", "fnr"]
    _print_rows("CDnet pixel-level measures", "video", rows, keys, keep=4)
