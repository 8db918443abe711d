"""Fixtures of the tuning tests."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from spot_framework.jobs import Execution
from spot_framework.scoring.settings import Scoring
from spot_framework.tuning.settings import ExplorerSettings, TuneTargets
from spot_framework.tuning.table import tune_table
from spot_framework.tuning.tune import tune_method

_GROUPS = {
    "explorer": (ExplorerSettings, ("strategy", "budget", "seed", "batch", "surrogate",
                                    "patience", "pool")),
    "targets": (TuneTargets, ("objectives", "reference", "transfer")),
    "scoring": (Scoring, ("protocol", "max_size")),
}  # fmt: skip


def _tune_flat(method: Any, datasets: list[str], **options: Any) -> dict[str, Any]:
    """``tune_method`` with its settings given as flat options, as the tests vary them
    one at a time (``strategy="random", budget="2", jobs=2, ...``)."""
    given: dict[str, Any] = {}
    for name, (settings, fields) in _GROUPS.items():
        chosen = {f: options.pop(f) for f in fields if f in options}
        if "objectives" in chosen:
            chosen["objectives"] = tuple(chosen["objectives"])
        if chosen:
            given[name] = settings(**chosen)
    if "executor" in options or "jobs" in options:
        given["execution"] = Execution(options.pop("executor", "local"), options.pop("jobs", 1))
    return tune_method(method, datasets, **options, **given)


@pytest.fixture
def tune_flat() -> Callable[..., dict[str, Any]]:
    """``tune_flat(method, datasets, strategy=..., budget=..., out=..., ...)``."""
    return _tune_flat


def _table_flat(table: Any, **options: Any) -> dict[str, Any]:
    """``tune_table`` with its explorer's settings given as flat options."""
    fields = _GROUPS["explorer"][1]
    chosen = {f: options.pop(f) for f in fields if f in options}
    return tune_table(table, **options, explorer=ExplorerSettings(**chosen))


@pytest.fixture
def table_flat() -> Callable[..., dict[str, Any]]:
    """``table_flat(table, knobs=..., minimise=..., strategy=..., budget=..., out=...)``."""
    return _table_flat
