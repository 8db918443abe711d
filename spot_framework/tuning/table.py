"""``spot-bench tune-table``: explore a table of precomputed samples."""

from __future__ import annotations

import fnmatch
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from spot_framework import strict_json
from spot_framework.errors import UsageError
from spot_framework.files import atomic_write
from spot_framework.specs import split_names
from spot_framework.tuning.explorers import (
    Exploration,
    check_sherlock_objectives,
    explore,
    parse_budget,
    warn_partial_grid,
)
from spot_framework.tuning.pareto import adrs, hypervolume_2d, pareto_mask
from spot_framework.tuning.plots import plot_front
from spot_framework.tuning.references import numeric_column, read_table
from spot_framework.tuning.settings import DEFAULT_SURROGATE, ExplorerSettings


def tune_table(
    table: Path,
    *,
    knobs: str,
    minimise: Sequence[str],
    maximise: Sequence[str],
    out: Path,
    explorer: ExplorerSettings = ExplorerSettings(),
) -> dict[str, Any]:
    """Explore a table of precomputed samples (a lookup objective); ADRS to its exact
    front. ``knobs``: the knob columns (comma-separated glob patterns)."""
    strategy, budget = explorer.strategy, explorer.budget
    objectives = [*minimise, *maximise]
    both = sorted(set(minimise) & set(maximise))
    if both or len(set(objectives)) != len(objectives):
        raise UsageError(
            f"--minimise/--maximise: {', '.join(both)} cannot be both minimised and maximised"
            if both
            else f"--minimise/--maximise: an objective named twice in {objectives}"
        )
    check_sherlock_objectives(strategy, objectives, "--minimise/--maximise")
    if (out / "tune.json").is_file():  # its samples.csv would be overwritten
        raise UsageError(
            f"--out {out} holds a method's tune (tune.json): its samples are not a "
            "table's. Use another --out"
        )
    frame, lines = read_table(table)
    patterns = split_names(knobs)
    knob_columns = [c for c in frame.columns if any(fnmatch.fnmatch(c, p) for p in patterns)]
    missing = [c for c in objectives if c not in frame.columns]
    if not knob_columns or missing:
        raise UsageError(
            f"{table}: knobs {knobs!r} match {knob_columns or 'no column'}; missing objective "
            f"columns {missing}; columns are {', '.join(frame.columns)}"
        )
    for column in [*knob_columns, *objectives]:
        frame[column] = numeric_column(frame[column], table, lines)
    directions = ["min"] * len(minimise) + ["max"] * len(maximise)
    values = frame[objectives].to_numpy(np.float64)
    raw = frame[knob_columns].to_numpy(np.float64)
    features = np.log(raw) if np.all(raw > 0) else raw
    size = len(frame)
    chosen = parse_budget(budget, size)
    warn_partial_grid(strategy, chosen, size)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    if strategy == "grid":
        run = Exploration(list(range(chosen)), values[:chosen].tolist(), ["grid"] * chosen)
    else:
        run = explore(explorer, features, lambda i: values[i].tolist(), directions, chosen)
    overhead = (time.perf_counter() - start) / max(len(run.indices), 1)
    sampled = frame.iloc[run.indices].assign(action=run.actions)
    atomic_write(out / "samples.csv", sampled.to_csv(index=False))
    found = values[run.indices]
    front_mask = pareto_mask(found, directions)
    atomic_write(out / "pareto.csv", sampled[front_mask].to_csv(index=False))
    reference = values[pareto_mask(values, directions)]
    summary = {
        "table": str(table),
        "strategy": strategy,
        "space": size,
        "budget": chosen,
        "objectives": dict(zip(objectives, directions, strict=True)),
        "knobs": knob_columns,
        "samples": len(run.indices),
        "pareto_points": int(front_mask.sum()),
        "reference_points": len(reference),
        "adrs": adrs(reference, found[front_mask], directions),
        "explorer_seconds_per_sample": overhead,
        "complete": True,  # a lookup: written once, at the end
    }
    if strategy in ("random", "sherlock"):
        summary["seed"] = explorer.seed
    if strategy == "sherlock":
        summary["surrogate"] = explorer.surrogate or DEFAULT_SURROGATE
    if len(objectives) == 2:
        bound = values.max(axis=0) * np.where(np.array(directions) == "min", 1.1, 0.0)
        summary["hypervolume"] = hypervolume_2d(found[front_mask], directions, bound)
    if len(objectives) in (2, 3):
        plot_front(out / "pareto.png", found, found[front_mask], objectives, directions)
    atomic_write(out / "summary.json", strict_json.dumps(summary, indent=2))
    return summary
