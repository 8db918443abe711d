"""A study's lines: per method and dataset, the means of its rows with their bootstrap
intervals, and the paired rankings (pure functions of the rows; ``study.py`` computes
the rows, ``study_report.py`` writes them)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from spot_framework.tuning.uncertainty import SUPPORTED, bootstrap_interval, paired_share

ROLES = ("default", "best", "heldout")


def track_scores() -> tuple[str, ...]:
    """The scores a study runs its defaults, tuned and held-out configurations in full
    for, beside F1: the metric table's ``study`` output (HOTA, MOTA, IDF1, then any a
    plugin's score family shows there)."""
    from spot_framework.scoring.families import metric_table

    return tuple(metric_table().names("study"))


def row_columns() -> list[str]:
    """The columns of a study's rows (``study.csv``)."""
    return [
        "method", "dataset", "sweep_key", "sweep_value", "sequence", "samples",
        "default_f1", "best_f1", "ap", "heldout_f1", "heldout_from", "best_configuration",
        "heldout_configuration",
        *(f"{role}_{score}" for score in track_scores() for role in ROLES),
        "group", "group_heldout_f1", "default_ms_per_frame",
    ]  # fmt: skip


def mean_of(values: Sequence[Any]) -> float | None:
    present = [float(v) for v in values if v is not None]
    return float(np.mean(present)) if present and len(present) == len(values) else None


def interval_of(values: Sequence[Any]) -> list[float] | None:
    """The 95 % bootstrap interval over sequences of the mean (None: a value missing,
    or one sequence)."""
    if any(v is None for v in values):
        return None
    found = bootstrap_interval([float(v) for v in values])
    return None if found is None else list(found)


def comparisons(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per dataset, the methods ranked by held-out F1, each against the next one down:
    the share of paired bootstrap resamples of the sequences in which it is above it,
    and whether that share supports the ranking (``uncertainty.SUPPORTED``)."""
    by_dataset: dict[str, dict[str, dict[str, float]]] = {}
    for row in rows:
        if row.get("heldout_f1") is None:
            continue
        scores = by_dataset.setdefault(row["dataset"], {}).setdefault(row["method"], {})
        scores[row["sequence"]] = float(row["heldout_f1"])
    found = []
    for dataset, methods in by_dataset.items():
        common = sorted(set.intersection(*(set(s) for s in methods.values())))
        if len(common) < 2 or len(methods) < 2:
            continue
        ranked = sorted(methods, key=lambda m: -float(np.mean([methods[m][s] for s in common])))
        for upper, lower in zip(ranked, ranked[1:], strict=False):
            share = paired_share(
                [methods[upper][s] for s in common], [methods[lower][s] for s in common]
            )
            found.append(
                {
                    "dataset": dataset,
                    "method": upper,
                    "over": lower,
                    "sequences": len(common),
                    "share": share,
                    "supported": share >= SUPPORTED,
                }
            )
    return found


def dataset_lines(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per method and dataset: mean F1 at defaults, mean best F1, mAP, mean held-out F1
    (the thesis's Tables 5.2 and 5.3 by dataset; held-out is the headline)."""
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["method"], row["dataset"]), []).append(row)
    lines = []
    for (method, dataset), members in groups.items():
        lines.append(
            {
                "method": method,
                "dataset": dataset,
                "sweep_key": members[0].get("sweep_key", ""),
                "sweep_value": members[0].get("sweep_value", ""),
                "sequences": len(members),
                "default_f1": mean_of([r["default_f1"] for r in members]),
                "best_f1": mean_of([r["best_f1"] for r in members]),
                "map": mean_of([r["ap"] for r in members]),
                "heldout_f1": mean_of([r["heldout_f1"] for r in members]),
                "heldout_f1_interval": interval_of([r["heldout_f1"] for r in members]),
                "ms_per_frame": mean_of([r.get("default_ms_per_frame") for r in members]),
                **{
                    f"{role}_{score}": mean_of([r.get(f"{role}_{score}") for r in members])
                    for role in ROLES
                    for score in track_scores()
                },
            }
        )
    return lines
