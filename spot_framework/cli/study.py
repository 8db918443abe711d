"""``spot-bench study``: every method at its defaults and tuned, held out."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from spot_framework import strict_json
from spot_framework.cli.display import ProgressLine, fmt, keep_numbers_whole, print_fitted
from spot_framework.cli.options import (
    check_jobs,
    check_size_limit,
    datasets_option,
    default_out,
    executor_option,
    jobs_option,
    max_size_option,
    methods_option,
    pool_option,
    pool_value,
    protocol_option,
    split_specs,
    timeout_option,
)
from spot_framework.jobs import Execution


@click.command()
@methods_option
@datasets_option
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
    "--group",
    "groups",
    multiple=True,
    help="NAME=DATASET: put one of --datasets in a group (every dataset in one, two "
    "groups or more); each group is then also scored with the configuration chosen on "
    "the others (held out across datasets); repeatable.",
)
@click.option(
    "--tune-window",
    type=click.IntRange(1, None),
    default=None,
    help="Tune and choose on each video's first N scored frames only (window=N; the "
    "frames before them kept); the figures reported are full runs of what was chosen. "
    "Makes slow methods affordable with the same budget as the rest.",
)
@click.option(
    "--tune-lead",
    type=click.IntRange(0, None),
    default=None,
    help="Tune and choose with only the N frames before each video's first scored one "
    "(lead=N: a CDnet video's 470-1,000 frames before its temporal ROI cut to a model's "
    "warm-up); the figures reported are full runs of what was chosen.",
)
@click.option(
    "--out",
    "out",
    type=click.Path(file_okay=False, path_type=Path),
    default=None,
    help="Output folder (default: a new folder under ./spot-results/); rerunning with it "
    "recomputes nothing finished.",
)
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0, 2**32 - 1))
@protocol_option
@max_size_option("default: each sequence's own (VISO 35, baboons 55)")
@jobs_option("Tunes' batches and full runs scored")
@executor_option()
@pool_option
@timeout_option("a tune's batch of configurations, or a full run's cell")
@click.option("--json", "as_json", is_flag=True, help="Print study.json.")
def study(
    methods: str,
    datasets: str,
    budget: int,
    strategy: str,
    sweeps: tuple[str, ...],
    groups: tuple[str, ...],
    tune_window: int | None,
    tune_lead: int | None,
    out: Path | None,
    seed: int,
    protocol: str,
    max_size: float | None,
    jobs: int,
    executor: str | None,
    pool: int | None,
    cell_timeout: float | None,
    as_json: bool,
) -> None:
    """Every method at its defaults and tuned with one budget, with held-out scores."""
    from spot_framework.methods import load_method
    from spot_framework.scoring.detection import parse_protocol
    from spot_framework.scoring.settings import Scoring
    from spot_framework.tuning.settings import StudySettings
    from spot_framework.tuning.study import check_study_options, run_study

    check_size_limit(protocol)
    check_jobs(executor, jobs)
    loaded = [load_method(name) for name in split_specs(methods)]
    pairs = tuple(_group_pair(text) for text in groups)
    check_study_options(
        loaded,
        split_specs(datasets),
        budget=budget,
        strategy=strategy,
        sweeps=sweeps,
        groups=pairs,
    )
    out = out or default_out("study-")
    with ProgressLine("study") as bar:
        document = run_study(
            loaded,
            split_specs(datasets),
            out=out,
            design=StudySettings(
                budget,
                strategy,
                tuple(sweeps),
                seed,
                pool_value(pool),
                groups=pairs,
                tune_window=tune_window,
                tune_lead=tune_lead,
            ),
            scoring=Scoring(parse_protocol(protocol), max_size),
            execution=Execution.from_cli(executor, jobs, None, cell_timeout),
            progress=bar.update,
        )
    if as_json:
        click.echo(strict_json.dumps(document, indent=2))
        return
    _print_study(document)
    click.echo(f"wrote study.json, study.csv and report.md to {out}", err=True)


def _group_pair(text: str) -> tuple[str, str]:
    """``NAME=DATASET`` as ``(name, dataset)``."""
    from spot_framework.errors import UsageError
    from spot_framework.specs import split_assignment

    pair = split_assignment(text)
    if pair is None or not pair[1]:
        raise UsageError(f"--group {text!r}: write NAME=DATASET, e.g. real=cdnet:/data/devset")
    return pair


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
                "held-out F1": fmt(line["heldout_f1"]),
                "defaults F1": fmt(line["default_f1"]),
                "tuned F1": fmt(line["best_f1"]),
                "mAP": fmt(line["map"]),
                "held-out HOTA": fmt(line.get("heldout_hota")),
            }
            table.add_row(*(values[name] for name in shown))
        return keep_numbers_whole(table)

    keys = ["method", "dataset", "held-out F1", "defaults F1", "tuned F1", "mAP", "held-out HOTA"]
    print_fitted(build, keys, keep=3)
    if document.get("groups"):

        def across(shown: list[str]) -> Any:
            table = Table(title="held out across groups (chosen on the other groups)")
            for name in shown:
                table.add_column(name, justify="right" if "F1" in name else "left")
            for line in document["groups"]:
                values = {
                    "method": line["method"],
                    "reported on": line["group"],
                    "chosen on": ", ".join(line["chosen_on"]),
                    "held-out F1": fmt(line["heldout_f1"]),
                    "F1 where chosen": fmt(line["chosen_on_f1"]),
                }
                table.add_row(*(values[name] for name in shown))
            return keep_numbers_whole(table)

        names = ["method", "reported on", "chosen on", "held-out F1", "F1 where chosen"]
        print_fitted(across, names, keep=3)
