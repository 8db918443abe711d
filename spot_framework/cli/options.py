"""Options that mean the same in every command that takes them, and their checks."""

from __future__ import annotations

import datetime
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import click

from spot_framework.specs import split_specs

__all__ = [
    "DEFAULT_DATASETS",
    "check_jobs",
    "check_size_limit",
    "datasets_option",
    "default_out",
    "executor_option",
    "jobs_option",
    "max_size_option",
    "methods_option",
    "mot_threshold_option",
    "pool_option",
    "pool_value",
    "protocol_option",
    "refuse_given",
    "split_specs",
]

F = TypeVar("F", bound=Callable[..., Any])


DEFAULT_DATASETS = "synthetic-viso,synthetic-baboon"


pool_option = click.option(
    "--pool",
    type=click.IntRange(0, None),
    default=None,
    help="sherlock, on a space larger than this: candidates its models predict per step "
    "(a fresh random draw, with the measured front's neighbours; default 50000; 0: all).",
)


def pool_value(pool: int | None) -> int | None:
    """``--pool`` as the explorers take it: the default when not given, None for 0."""
    from spot_framework.tuning.settings import DEFAULT_POOL

    return DEFAULT_POOL if pool is None else (pool or None)


protocol_option = click.option(
    "--protocol",
    default="final",
    show_default=True,
    help="How detections are matched and counted: final, problem1, problem2, iou:T or "
    "distance:D (docs/evaluation.md).",
)


def max_size_option(default_help: str) -> Callable[[F], F]:
    """``--max-size``, whose default differs: a run knows each sequence's own."""
    return click.option(
        "--max-size",
        type=click.FloatRange(min=0, min_open=True),
        default=None,
        callback=_finite,
        help=f"Largest detection width/height counted (problem2, final); {default_help}.",
    )


def _finite(context: click.Context, parameter: click.Parameter, value: float | None) -> Any:
    """A number option's value, refused when it is not finite (nan, inf)."""
    import math

    if value is not None and not math.isfinite(value):
        raise click.BadParameter(f"{value} is not a finite number", context, parameter)
    return value


methods_option = click.option(
    "--methods",
    "-m",
    required=True,
    help="Comma-separated method names, .toml paths or NAME:kind.field=value overrides.",
)


datasets_option = click.option(
    "--datasets",
    "-d",
    default=DEFAULT_DATASETS,
    show_default=True,
    help="Comma-separated dataset specs, KIND[:ARGUMENT][:key=value,...].",
)


mot_threshold_option = click.option(
    "--mot-threshold",
    default="any",
    show_default=True,
    help="IoU for a MOT match: 'any' overlap (VISO) or e.g. 0.5 (MOTChallenge).",
)


def jobs_option(what: str) -> Callable[[F], F]:
    """``--jobs``/``-j``: how many jobs run at once (``what`` says what a job is)."""
    return click.option(
        "--jobs",
        "-j",
        type=click.IntRange(1, 256),
        default=1,
        show_default=True,
        help=f"{what} at once (a local process pool when > 1).",
    )


def timeout_option(what: str) -> Callable[[F], F]:
    """``--cell-timeout``: seconds a job may take before it is stopped."""
    return click.option(
        "--cell-timeout",
        type=click.FloatRange(min=0, min_open=True),
        default=None,
        help=f"Seconds {what} may take; past them it is stopped (default: no limit).",
    )


def executor_option(applies: str = "") -> Callable[[F], F]:
    """``--executor``: where jobs run."""
    return click.option(
        "--executor",
        default=None,
        help=f"{applies}local, process or dask://HOST:PORT (default: local, or process with "
        "--jobs > 1).",
    )


def default_out(prefix: str = "") -> Path:
    """A new folder under ``./spot-results/``, named by the time."""
    return Path("spot-results") / (prefix + datetime.datetime.now().strftime("%Y%m%d-%H%M%S"))


def refuse_given(names: Sequence[str], applies: str) -> None:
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


def check_size_limit(protocol: str) -> None:
    """``--max-size`` is the size limit of ``problem2`` and ``final``; the other
    protocols have none, and would ignore it."""
    if protocol not in ("problem2", "final"):
        refuse_given(("max_size",), f"to --protocol problem2 or final, not {protocol}")


def check_jobs(executor: str | None, jobs: int) -> None:
    """``run --executor local`` runs one cell at a time in this process: more jobs would
    be ignored. (tune's ``--jobs`` also sets its batch, which a local run keeps.)"""
    if executor == "local" and jobs > 1:
        raise click.UsageError(
            f"--jobs {jobs} needs --executor process or dask://...: local runs one at a time"
        )
