"""``spot-bench tune``: explore a method's ``[space]`` (or a table of samples).

Outputs under ``--out``: ``samples.csv`` (every configuration tried, its scores and
its cost; appended as samples finish, so a restarted run never computes a sample
twice), ``pareto.csv``, ``summary.json`` (AP per sequence, mAP, hypervolume, ADRS when
a reference front is known) and ``pareto.png``.
"""

from __future__ import annotations

import csv
import fnmatch
import json
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from spot_framework.datasets.base import open_dataset
from spot_framework.errors import UsageError
from spot_framework.methods import Method, space_grid
from spot_framework.scoring.ap import average_precision
from spot_framework.tuning.explorers import Exploration, random_search, sherlock
from spot_framework.tuning.grid import evaluate_shared
from spot_framework.tuning.pareto import adrs, hypervolume_2d, pareto_mask


def parse_budget(text: str | None, size: int) -> int:
    """``N`` samples or ``P%`` of the space (default: the whole space)."""
    if text is None:
        return size
    try:
        if text.endswith("%"):
            value = int(round(float(text[:-1]) / 100 * size))
        else:
            value = int(text)
    except ValueError:
        raise UsageError(f"--budget must be a number or a percentage, got {text!r}") from None
    if value < 1:
        raise UsageError(f"--budget {text!r} is less than one sample of {size}")
    return min(value, size)


class SampleLog:
    """``samples.csv``, appended row by row; rows already there are reused."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = path
        self.columns = list(columns)
        self.rows: dict[str, dict[str, Any]] = {}
        if path.is_file():
            with open(path, newline="", encoding="utf-8") as handle:
                for row in csv.DictReader(handle):
                    self.rows[row["key"]] = row
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "w", newline="", encoding="utf-8") as handle:
                csv.DictWriter(handle, fieldnames=self.columns).writeheader()

    def add(self, row: dict[str, Any]) -> None:
        self.rows[row["key"]] = row
        with open(self.path, "a", newline="", encoding="utf-8") as handle:
            csv.DictWriter(handle, fieldnames=self.columns, extrasaction="ignore").writerow(row)
            handle.flush()


def _features(configs: list[dict[str, Any]], keys: list[str]) -> np.ndarray:
    columns = []
    for key in keys:
        values = [c[key] for c in configs]
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
            columns.append(np.asarray(values, np.float64))
        else:  # categorical: its index among the distinct values
            distinct = sorted({str(v) for v in values})
            columns.append(np.asarray([distinct.index(str(v)) for v in values], np.float64))
    return np.stack(columns, axis=1) if columns else np.zeros((len(configs), 0))


def _explore(
    strategy: str,
    features: np.ndarray,
    objective: Callable[[int], Sequence[float]],
    directions: list[str],
    budget: int,
    seed: int,
    done: Exploration,
) -> Exploration:
    if strategy == "random":
        return random_search(features, objective, budget, seed=seed, done=done)
    if strategy == "sherlock":
        return sherlock(features, objective, directions, budget, seed=seed, done=done)
    raise UsageError(f"unknown strategy {strategy!r}: grid, random or sherlock")


def _plot(path: Path, values: np.ndarray, front: np.ndarray, labels: Sequence[str]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(5, 4.5))
    axis.scatter(values[:, 0], values[:, 1], s=10, c="0.6", label="samples")
    order = np.argsort(front[:, 0])
    axis.plot(front[order, 0], front[order, 1], "o-", c="tab:red", label="Pareto front")
    axis.set_xlabel(labels[0])
    axis.set_ylabel(labels[1])
    axis.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def tune_method(
    method: Method,
    datasets: list[str],
    *,
    strategy: str,
    budget: str | None,
    out: Path,
    seed: int = 0,
    protocol: str = "final",
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Explore ``method``'s ``[space]`` on every sequence of ``datasets``."""
    keys = list(method.spec.space)
    if not keys:
        raise UsageError(f"method {method.name!r} has no [space] to explore")
    configs = space_grid(method)
    features = _features(configs, keys)
    size = len(configs)
    chosen = parse_budget(budget, size)
    columns = ["key", "sequence", *keys, "precision", "recall", "f1", "tp", "fp", "fn", "seconds"]
    log = SampleLog(out / "samples.csv", columns)
    summary: dict[str, Any] = {
        "method": method.name,
        "strategy": strategy,
        "space": size,
        "budget": chosen,
        "sequences": {},
    }
    directions = ["max", "max"]
    for spec in datasets:
        for sequence in open_dataset(spec).sequences():

            def key_of(index: int, name: str = sequence.name) -> str:
                return json.dumps([name, configs[index]], sort_keys=True)

            def measure(indices: list[int], name: str = sequence.name, seq: Any = sequence) -> None:
                todo = [i for i in indices if key_of(i, name) not in log.rows]
                if not todo:
                    return
                start = time.perf_counter()
                results = evaluate_shared(
                    method, [configs[i] for i in todo], seq, protocol=protocol
                )
                cost = (time.perf_counter() - start) / len(todo)
                for i, counts in zip(todo, results, strict=True):
                    log.add(
                        {
                            "key": key_of(i, name),
                            "sequence": name,
                            **configs[i],
                            "precision": counts.precision,
                            "recall": counts.recall,
                            "f1": counts.f1,
                            "tp": counts.tp,
                            "fp": counts.fp,
                            "fn": counts.fn,
                            "seconds": cost,
                        }
                    )
                    if progress is not None:
                        progress(len(log.rows), chosen)

            def objective(index: int) -> list[float]:
                measure([index])
                row = log.rows[key_of(index)]
                return [float(row["precision"]), float(row["recall"])]

            if strategy == "grid":
                order = list(range(size))[:chosen]
                # stream group by group: the tree shares work within each batch
                batch = 512
                for start in range(0, len(order), batch):
                    measure(order[start : start + batch])
                indices = order
            else:
                done = Exploration()
                run = _explore(strategy, features, objective, directions, chosen, seed, done)
                indices = run.indices
            rows = [log.rows[key_of(i)] for i in indices]
            values = np.array([[float(r["precision"]), float(r["recall"])] for r in rows])
            mask = pareto_mask(values, directions)
            front = values[mask]
            summary["sequences"][sequence.name] = {
                "samples": len(rows),
                "pareto_points": int(mask.sum()),
                "ap": average_precision(front),
                "hypervolume": hypervolume_2d(front, directions, np.zeros(2)),
                "best_f1": max(float(r["f1"]) for r in rows),
            }
            with open(
                out / f"pareto-{sequence.name}.csv", "w", newline="", encoding="utf-8"
            ) as handle:
                writer = csv.DictWriter(handle, fieldnames=columns, extrasaction="ignore")
                writer.writeheader()
                for row, keep in zip(rows, mask, strict=True):
                    if keep:
                        writer.writerow(row)
            _plot(out / f"pareto-{sequence.name}.png", values, front, ["precision", "recall"])
    aps = [s["ap"] for s in summary["sequences"].values()]
    summary["map"] = float(np.mean(aps)) if aps else math.nan
    (out / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    return summary


def tune_table(
    table: Path,
    *,
    knobs: str,
    minimise: Sequence[str],
    maximise: Sequence[str],
    strategy: str,
    budget: str | None,
    out: Path,
    seed: int = 0,
) -> dict[str, Any]:
    """Explore a table of precomputed samples (a lookup objective); ADRS to its exact front."""
    import pandas as pd

    if not table.is_file():
        raise UsageError(f"{table}: no such table")
    frame = pd.read_csv(table)
    patterns = [p.strip() for p in knobs.split(",")]
    knob_columns = [c for c in frame.columns if any(fnmatch.fnmatch(c, p) for p in patterns)]
    objectives = [*minimise, *maximise]
    missing = [c for c in objectives if c not in frame.columns]
    if not knob_columns or missing:
        raise UsageError(
            f"{table}: knobs {knobs!r} match {knob_columns or 'no column'}; missing objective "
            f"columns {missing}; columns are {', '.join(frame.columns)}"
        )
    directions = ["min"] * len(minimise) + ["max"] * len(maximise)
    values = frame[objectives].to_numpy(np.float64)
    raw = frame[knob_columns].to_numpy(np.float64)
    features = np.log(raw) if np.all(raw > 0) else raw
    size = len(frame)
    chosen = parse_budget(budget, size)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    if strategy == "grid":
        run = Exploration(list(range(chosen)), values[:chosen].tolist(), ["grid"] * chosen)
    else:
        run = _explore(
            strategy,
            features,
            lambda i: values[i].tolist(),
            directions,
            chosen,
            seed,
            Exploration(),
        )
    overhead = (time.perf_counter() - start) / max(len(run.indices), 1)
    sampled = frame.iloc[run.indices].assign(action=run.actions)
    sampled.to_csv(out / "samples.csv", index=False)
    found = values[run.indices]
    front_mask = pareto_mask(found, directions)
    sampled[front_mask].to_csv(out / "pareto.csv", index=False)
    reference = values[pareto_mask(values, directions)]
    summary = {
        "table": str(table),
        "strategy": strategy,
        "space": size,
        "budget": chosen,
        "objectives": dict(zip(objectives, directions, strict=True)),
        "pareto_points": int(front_mask.sum()),
        "reference_points": len(reference),
        "adrs": adrs(reference, found[front_mask], directions),
        "explorer_seconds_per_sample": overhead,
    }
    if len(objectives) == 2:
        bound = values.max(axis=0) * np.where(np.array(directions) == "min", 1.1, 0.0)
        summary["hypervolume"] = hypervolume_2d(found[front_mask], directions, bound)
        _plot(out / "pareto.png", found, found[front_mask], objectives)
    (out / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    return summary
