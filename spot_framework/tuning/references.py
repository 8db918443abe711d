"""Reference fronts (``--reference``), transferred configurations (``--transfer``) and
the distances (ADRS) between fronts."""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from spot_framework.errors import DataError, UsageError
from spot_framework.tuning.log import objective_directions
from spot_framework.tuning.pareto import pareto_mask


def objective_values(rows: Sequence[Mapping[str, Any]], objectives: Sequence[str]) -> np.ndarray:
    return np.array([[float(r[o]) for o in objectives] for r in rows], np.float64).reshape(
        len(rows), len(objectives)
    )


def hypervolume_bound(values: np.ndarray, directions: Sequence[str]) -> np.ndarray:
    """Origin for maximised objectives (scores are >= 0), 10 % past the worst for minimised."""
    worst = values.max(axis=0) if len(values) else np.ones(len(directions))
    return np.where(np.array(directions) == "min", worst * 1.1 + 1e-12, 0.0)


def distance_to_front(
    points: np.ndarray, front: np.ndarray, directions: Sequence[str]
) -> np.ndarray:
    """Per point: how much worse, relatively, it is than its closest front point.

    ``min_f max_j`` of the relative shortfall (the ADRS distance, seen from the
    point): 0 for a point on or beyond the front.
    """
    points = np.asarray(points, np.float64).reshape(-1, len(directions))
    front = np.asarray(front, np.float64).reshape(-1, len(directions))
    if len(front) == 0:
        return np.full(len(points), np.inf)
    signs = np.array([1.0 if d == "min" else -1.0 for d in directions])
    scale = np.maximum(np.abs(front), 1e-12)
    shortfall = (points[:, None, :] - front[None, :, :]) * signs / scale[None, :, :]
    result: np.ndarray = np.maximum(shortfall, 0.0).max(axis=2).min(axis=1)
    return result


def read_reference(path: Path, objectives: Sequence[str]) -> dict[str | None, np.ndarray]:
    """A reference front per sequence (``sequence`` column) or for all (key ``None``)."""
    if not path.is_file():
        raise UsageError(f"--reference {path}: no such file")
    frame, lines = read_table(path)
    missing = [o for o in objectives if o not in frame.columns]
    if missing:
        raise UsageError(
            f"--reference {path}: no column {', '.join(missing)} "
            f"(columns: {', '.join(map(str, frame.columns))})"
        )
    for name in objectives:
        frame[name] = numeric_column(frame[name], path, lines)
    if "sequence" not in frame.columns:
        return {None: frame[list(objectives)].to_numpy(np.float64)}
    return {
        str(name): group[list(objectives)].to_numpy(np.float64)
        for name, group in frame.groupby("sequence")
    }


def read_transfer(
    path: Path, keys: Sequence[str], objectives: Sequence[str]
) -> dict[str, list[dict[str, Any]]]:
    """The Pareto configurations of each sequence in an earlier run's ``samples.csv``."""
    if not path.is_file():
        raise UsageError(f"--transfer {path}: no such file")
    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        needed = ["key", "sequence", *objectives]
        missing = [c for c in needed if c not in (reader.fieldnames or [])]
        if missing:
            raise UsageError(
                f"--transfer {path}: not a samples.csv (no column {', '.join(missing)})"
            )
        rows = list(reader)
    by_sequence: dict[str, list[dict[str, Any]]] = {}
    for line, row in enumerate(rows, start=2):
        try:
            _, config = json.loads(row["key"])
        except (ValueError, TypeError):
            raise UsageError(f"{path}:{line}: key {row['key']!r} is not a sample key") from None
        if not set(config) <= set(keys):  # the defaults' sample may leave some out
            raise UsageError(
                f"{path}:{line}: its configuration has {', '.join(sorted(config))}, but this "
                f"method's [space] has {', '.join(sorted(keys))}"
            )
        by_sequence.setdefault(row["sequence"], []).append({**row, "_config": config})
    directions = [objective_directions()[o] for o in objectives]
    fronts = {}
    for name, members in by_sequence.items():
        mask = pareto_mask(objective_values(members, objectives), directions)
        fronts[name] = [m["_config"] for m, keep in zip(members, mask, strict=True) if keep]
    return fronts


def read_table(path: Path) -> tuple[Any, list[int]]:
    """A table of samples (CSV with a header line), and the file line of each row.

    Blank lines are skipped; a row with another number of fields than the header, a
    file that is not UTF-8 text or has no rows is a :class:`DataError` naming the
    file (and the line). Every field is text: :func:`numeric_column` makes the
    columns that must be numbers so, or says where one is not.
    """
    import pandas as pd

    if not path.is_file():
        raise UsageError(f"{path}: no such table")
    rows: list[list[str]] = []
    lines: list[int] = []
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            reader = csv.reader(handle)
            header = [name.strip() for name in next(reader, [])]
            for row in reader:
                if not any(field.strip() for field in row):
                    continue
                if len(row) != len(header):
                    raise DataError(
                        f"{path}:{reader.line_num}: {len(row)} fields, the header has "
                        f"{len(header)} ({', '.join(header)})"
                    )
                rows.append([field.strip() for field in row])
                lines.append(reader.line_num)
    except UnicodeDecodeError as error:
        raise DataError(f"{path}: not a UTF-8 text table ({error.reason})") from None
    except csv.Error as error:
        raise DataError(f"{path}:{reader.line_num}: {error}") from None
    if not header or not rows:
        raise DataError(f"{path}: no {'rows under the header' if header else 'header line'}")
    twice = sorted({name for name in header if header.count(name) > 1})
    if twice:
        raise DataError(f"{path}:1: column {', '.join(map(repr, twice))} named more than once")
    return pd.DataFrame(rows, columns=header), lines


def numeric_column(column: Any, path: Path, lines: list[int]) -> Any:
    """``column`` as finite numbers, or a DataError at the first row that is not one."""
    import pandas as pd

    numbers = pd.to_numeric(column, errors="coerce")
    bad = ~np.isfinite(numbers.to_numpy(np.float64))
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise DataError(
            f"{path}:{lines[row]}: column {column.name!r}: {column.iloc[row]!r} is not a "
            "finite number" + (f" (nor are {bad.sum() - 1} more rows)" if bad.sum() > 1 else "")
        )
    return numbers
