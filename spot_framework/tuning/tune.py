"""``spot-bench tune``: explore a method's ``[space]`` (or a table of samples).

Outputs under ``--out``: ``samples.csv`` (every configuration tried, its scores and
its cost; appended as samples finish, so a restarted run never computes a sample
twice), ``pareto.csv``, ``summary.json`` (AP per sequence, mAP, hypervolume, ADRS when
a reference front is known), ``pareto.png``, and ``tune.json`` (what the scores depend
on besides the configuration: a rerun that differs there is refused, see
:class:`Manifest`).
"""

from __future__ import annotations

import csv
import fnmatch
import io
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, get_args

import numpy as np

from spot_framework import _json as strict_json
from spot_framework._warnings import call_relaying_warnings, relay
from spot_framework.datasets.base import open_dataset
from spot_framework.datasets.cache import FrameCache, sequence_for
from spot_framework.errors import DataError, UsageError
from spot_framework.methods import Method, space_grid
from spot_framework.scoring.ap import average_precision
from spot_framework.scoring.detection import DetectionCounts
from spot_framework.tuning.explorers import (
    DEFAULT_SURROGATE,
    Exploration,
    Surrogate,
    random_search,
    sherlock,
)
from spot_framework.tuning.grid import evaluate_shared
from spot_framework.tuning.pareto import adrs, hypervolume_2d, pareto_mask


def _check_sherlock_objectives(strategy: str, objectives: Sequence[str], option: str) -> None:
    if strategy == "sherlock" and len(objectives) not in (2, 3):
        raise UsageError(
            f"--strategy sherlock explores two or three objectives; {option} gives "
            f"{len(objectives)}"
        )


def parse_budget(text: str | None, size: int) -> int:
    """``N`` samples or ``P%`` of the space (default: the whole space)."""
    if text is None:
        return size
    try:
        if text.endswith("%"):
            percent = float(text[:-1])
            value = int(round(percent / 100 * size))
        else:
            percent, value = None, int(text)
    except ValueError:
        raise UsageError(f"--budget must be a number or a percentage, got {text!r}") from None
    if percent is not None and percent > 100:
        raise UsageError(f"--budget {text}: a share of the space is at most 100%")
    if value < 1:
        raise UsageError(f"--budget {text!r} is less than one sample of {size}")
    if value > size:
        import warnings

        warnings.warn(
            f"--budget {text} is more than the {size} configurations of the space: "
            f"all {size} are tried",
            stacklevel=2,
        )
    return min(value, size)


def _warn_partial_grid(strategy: str, chosen: int, size: int) -> None:
    """A grid cut short is the first configurations in the grid's order (the first
    values of the first knobs only), not a sample of the space: say so."""
    if strategy == "grid" and chosen < size:
        import warnings

        warnings.warn(
            f"--strategy grid with a budget of {chosen} of {size} tries the first {chosen} "
            "configurations in grid order, not a sample of the whole space (use --strategy "
            "random or sherlock for that)",
            stacklevel=3,
        )


class SampleLog:
    """``samples.csv``, appended row by row; rows already there are reused."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = path
        self.columns = list(columns)
        self.rows: dict[str, dict[str, Any]] = {}
        self.on_add: Callable[[], None] | None = None  # told of each new row, once written
        if path.is_file():
            with open(path, newline="", encoding="utf-8") as handle:
                text = handle.read()
            damaged = False
            reader = csv.DictReader(io.StringIO(text))
            if text and "key" not in (reader.fieldnames or []):  # e.g. a table's samples
                raise UsageError(
                    f"{path}: not the samples of a method's tune (no 'key' column). "
                    "Use another --out"
                )
            for row in reader:
                # a run killed while appending leaves a short last line: drop it
                if None in row or any(row.get(c) in (None, "") for c in ("key", "seconds")):
                    damaged = True
                    continue
                self.rows[row["key"]] = row
            if damaged or (text and not text.endswith("\n")):
                self._rewrite()
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "w", newline="", encoding="utf-8") as handle:
                csv.DictWriter(handle, fieldnames=self.columns).writeheader()

    def _rewrite(self) -> None:
        temporary = self.path.with_name(f".{self.path.name}.tmp")
        with open(temporary, "w", newline="", encoding="utf-8") as handle:
            writer = csv.DictWriter(handle, fieldnames=self.columns, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(self.rows.values())
        temporary.replace(self.path)

    def add(self, row: dict[str, Any]) -> None:
        self.rows[row["key"]] = row
        with open(self.path, "a", newline="", encoding="utf-8") as handle:
            csv.DictWriter(handle, fieldnames=self.columns, extrasaction="ignore").writerow(row)
            handle.flush()
        if self.on_add is not None:
            self.on_add()


OBJECTIVE_DIRECTIONS = {
    "precision": "max",
    "recall": "max",
    "f1": "max",
    "tp": "max",
    "fp": "min",
    "fn": "min",
    "seconds": "min",
}
"""Objectives a method can be tuned for (columns of ``samples.csv``) and their sense."""


def parse_objectives(text: str | Sequence[str]) -> list[str]:
    """``precision,recall`` and the like: two or more known, distinct objectives."""
    names = [n.strip() for n in text.split(",")] if isinstance(text, str) else list(text)
    names = [n for n in names if n]
    unknown = [n for n in names if n not in OBJECTIVE_DIRECTIONS]
    if unknown:
        raise UsageError(
            f"--objectives: unknown {', '.join(unknown)}; choose from "
            f"{', '.join(OBJECTIVE_DIRECTIONS)}"
        )
    if len(names) < 2 or len(set(names)) != len(names):
        raise UsageError(f"--objectives needs two or more distinct objectives, got {text!r}")
    return names


class Manifest:
    """``tune.json``: what the scores in a folder's ``samples.csv`` depend on besides
    the configuration: the package version, the method's stages and their fixed
    settings, the protocol, the dataset spec each sequence came from, and how the costs
    were timed.

    A rerun in the same folder reuses the scores only when these agree. When one does
    not, it is refused with a usage error that says what differs (before, a tune on
    ``synthetic-viso:frames=30`` in a folder of ``frames=8`` samples reported the old
    scores as its own). The strategy, seed, budget and objectives may change: they
    choose among the configurations, they do not change a configuration's scores.
    """

    def __init__(
        self,
        out: Path,
        method: Method,
        scoring: tuple[str, float | None],
        alone: bool,
        rows: int,
    ) -> None:
        self.path = out / "tune.json"
        self.out = out
        self.seen: set[str] = set()  # the sequences of this run
        self.alone = alone
        stages = method.resolved_spec().model_dump(mode="json")["stages"]
        for knob in method.spec.space:  # every sample sets these itself
            kind, _, field_name = knob.partition(".")
            stages.get(kind, {}).get("config", {}).pop(field_name, None)
        from spot_framework import SCORING_VERSION, __version__

        self.data: dict[str, Any] = {
            "version": __version__,
            "scoring_version": SCORING_VERSION,
            "method": method.name,
            "stages": stages,
            "protocol": scoring[0],
            "max_size": scoring[1],  # None: each sequence's own
            "timing": "alone" if alone else "shared",
            "sequences": {},
        }
        if self.path.is_file():
            try:
                earlier = json.loads(self.path.read_text(encoding="utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError) as error:
                raise DataError(f"{self.path}: not a tune manifest ({error})") from None
            self._compare(earlier, alone, rows)
            self.data["sequences"] = dict(earlier.get("sequences", {}))
        elif rows:
            import warnings

            warnings.warn(
                f"{out / 'samples.csv'} has no tune.json beside it (an earlier version "
                "wrote it): its scores are reused unchecked",
                stacklevel=3,
            )
        self._write()

    def _compare(self, earlier: dict[str, Any], alone: bool, rows: int) -> None:
        def refuse(what: str) -> None:
            raise UsageError(
                f"--out {self.out} holds the samples of another tune: {what}. Use another "
                "--out (its samples.csv is kept as it is)"
            )

        if earlier.get("version", self.data["version"]) != self.data["version"]:
            refuse(  # as a run's cells are recomputed by another version (their keys)
                f"scored by spot-framework {earlier.get('version')}, this is {self.data['version']}"
            )
        if earlier.get("scoring_version", 1) != self.data["scoring_version"]:
            refuse(
                f"scored under scoring version {earlier.get('scoring_version', 1)}, "
                f"this is {self.data['scoring_version']}"
            )
        if earlier.get("stages") != self.data["stages"]:
            names = f"method {earlier.get('method')!r} there, {self.data['method']!r} here"
            refuse(f"{names}; {_first_difference(earlier.get('stages'), self.data['stages'])}")
        if earlier.get("protocol") != self.data["protocol"]:
            refuse(f"protocol {earlier.get('protocol')!r} there, {self.data['protocol']!r} here")
        if earlier.get("max_size") != self.data["max_size"]:
            refuse(
                f"--max-size {earlier.get('max_size')} there, {self.data['max_size']} here "
                "(None: each sequence's own)"
            )
        if alone and rows and earlier.get("timing") != "alone":
            refuse(
                "its costs were timed in shared-work batches, and the seconds objective "
                "needs each configuration timed alone"
            )
        # the folder's timing changes only when a sample timed another way is added
        self.data["timing"] = earlier.get("timing", "shared") if rows else self.data["timing"]

    def scored(self) -> None:
        """A sample was added: one timed in a shared batch makes the folder's costs
        shared-work costs."""
        if not self.alone and self.data["timing"] == "alone":
            self.data["timing"] = "shared"
            self._write()

    def sequence(self, name: str, spec: str) -> None:
        """Before a sequence is scored: it must come from the same dataset spec."""
        known = self.data["sequences"].get(name)
        if known is not None and known != spec and name in self.seen:
            raise UsageError(
                f"two datasets give a sequence named {name!r} ({known!r} and {spec!r}): "
                "their samples would share keys. Tune them with separate --out folders"
            )
        self.seen.add(name)
        if known is not None and known != spec:
            raise UsageError(
                f"--out {self.out} holds the samples of another tune: sequence {name!r} "
                f"came from {known!r} there, from {spec!r} here. Use another --out (its "
                "samples.csv is kept as it is)"
            )
        if known is None:
            self.data["sequences"][name] = spec
            self._write()

    def _write(self) -> None:
        temporary = self.path.with_name(".tune.json.tmp")
        temporary.write_text(strict_json.dumps(self.data, indent=2) + "\n", encoding="utf-8")
        temporary.replace(self.path)


def _first_difference(there: Any, here: dict[str, Any]) -> str:
    """The first stage, or stage setting, in which two manifests' stages differ."""
    there = there if isinstance(there, dict) else {}
    for kind in sorted(set(there) | set(here)):
        old, new = there.get(kind) or {}, here.get(kind) or {}
        if old.get("use") != new.get("use"):
            return f"{kind}: {old.get('use')} there, {new.get('use')} here"
        old_config, new_config = old.get("config") or {}, new.get("config") or {}
        for name in sorted(set(old_config) | set(new_config)):
            if old_config.get(name) != new_config.get(name):
                return (
                    f"{kind}.{name}: {old_config.get(name)!r} there, {new_config.get(name)!r} here"
                )
    return "their stages differ"


def _config_key(sequence: str, config: Mapping[str, Any]) -> str:
    return json.dumps([sequence, dict(config)], sort_keys=True)


_WARMED: set[tuple[str, str]] = set()  # (dataset, sequence) this process has timed on


def _timed_scores(
    method: Method,
    configs: list[dict[str, Any]],
    dataset: str,
    sequence: Any,
    scoring: tuple[str, float | None],
    alone: bool,
) -> tuple[list[DetectionCounts], float, dict[int, str]]:
    """Score a batch through the shared-work tree; its cost per configuration.

    ``alone`` (one configuration, timed for the ``seconds`` objective): frames the
    process keeps in memory are read before the clock starts, so that the first
    configuration on a sequence is not charged for decoding or rendering it, and the
    first configuration a process times on a sequence is run once untimed before (it
    was charged with the process's one-off costs, 19 ms against 6 for a small
    frame-differencing configuration). ``scoring``: the protocol and the size limit
    (None: the sequence's own).
    """
    from spot_framework.datasets.cache import CachedSequence

    protocol, max_size = scoring

    def score(failures: dict[int, str]) -> list[DetectionCounts]:
        return evaluate_shared(
            method, configs, sequence, protocol=protocol, max_size=max_size, failures=failures
        )

    if alone and isinstance(sequence, CachedSequence):
        for _ in sequence.frames():
            continue
    if alone and (dataset, sequence.name) not in _WARMED:
        score({})
        _WARMED.add((dataset, sequence.name))
    start = time.perf_counter()
    failures: dict[int, str] = {}
    counts = score(failures)
    return counts, (time.perf_counter() - start) / max(len(configs), 1), failures


def _evaluate_job(
    method_toml: str,
    configs: list[dict[str, Any]],
    dataset: str,
    sequence_name: str,
    scoring: tuple[str, float | None],
    reuse: bool = False,
    alone: bool = False,
) -> tuple[list[tuple[int, int, int]], float, dict[int, str]]:
    """One batch of configurations on one sequence, in a pool or cluster worker.

    ``reuse``: keep the sequence and its frames in this worker for the next jobs
    (pool workers, which end with the tune). ``alone``: see :func:`_timed_scores`.
    """
    import tomllib

    import cv2

    from spot_framework.methods import parse_method, resolve

    cv2.setNumThreads(1)  # parallel jobs share the cores
    method = resolve(parse_method(tomllib.loads(method_toml)))
    # a pool worker scores many jobs on the same sequences: open each once and replay
    # its frames (a pool lives for one tune; Dask workers outlive it, and do not)
    sequence = sequence_for(dataset, sequence_name, reuse=reuse)
    counts, cost, failures = _timed_scores(method, configs, dataset, sequence, scoring, alone)
    return [(c.tp, c.fp, c.fn) for c in counts], cost, failures


def _warn_failed(sequence: str, batch: list[dict[str, Any]], failures: dict[int, str]) -> None:
    """Say which configurations raised; they are scored as a failed run cell is."""
    import warnings

    for index, error in sorted(failures.items()):
        warnings.warn(
            f"{sequence}: configuration {batch[index]} failed ({error}); it is scored as a "
            "failed run: its frames from the failure on count their boxes as missed",
            stacklevel=2,
        )


class _Evaluator:
    """Scores configurations on a sequence, each once: in process, or on an executor."""

    BATCH = 512  # configurations per shared-work tree (bounds memory)

    def __init__(
        self,
        method: Method,
        log: SampleLog,
        *,
        scoring: tuple[str, float | None],
        executor: str,
        jobs: int,
        progress: Callable[[int, int], None] | None,
        total: int,
        alone: bool = False,
    ) -> None:
        from spot_framework import runner

        # alone: each configuration scored and timed by itself (the seconds objective
        # is a configuration's own cost, not its share of a shared-work batch)
        self.alone = alone
        self.method = method
        self.log = log
        self.scoring = scoring
        self.progress = progress
        self.total = total
        self.jobs = jobs
        self.executor = executor
        self.pool, self.inline, self.release = runner.make_executor(executor, jobs)
        self.reuse = not executor.startswith("dask://")  # pool workers end with the tune
        self.toml = method.resolved_spec().to_toml()
        self.frames = FrameCache()  # in process: each sequence rendered or read once
        self.shown: dict[Any, Any] = {}  # the workers' warnings, each shown once per tune

    def close(self) -> None:
        self.release()

    def measure(self, dataset: str, sequence: Any, configs: Sequence[Mapping[str, Any]]) -> None:
        name = sequence.name
        todo: dict[str, dict[str, Any]] = {}
        for config in configs:
            key = _config_key(name, config)
            if key not in self.log.rows:
                todo.setdefault(key, dict(config))
        if not todo:
            return
        pending = list(todo.values())
        size = self.BATCH if self.inline else min(self.BATCH, -(-len(pending) // self.jobs))
        size = 1 if self.alone else size
        batches = [pending[i : i + size] for i in range(0, len(pending), size)]
        if self.inline:
            cached = self.frames.wrap(sequence, (dataset, name))
            for batch in batches:
                scores, cost, failures = _timed_scores(
                    self.method, batch, dataset, cached, self.scoring, self.alone
                )
                _warn_failed(name, batch, failures)
                self._log(name, batch, [(c.tp, c.fp, c.fn) for c in scores], cost)
            return
        from concurrent import futures
        from concurrent.futures.process import BrokenProcessPool

        from spot_framework import runner

        # a worker that dies (a segfault, a kill) breaks the pool and every batch in
        # flight: their configurations are then scored one at a time on a fresh pool,
        # and one that dies alone is logged as a run that produced nothing. A batch
        # whose submission finds the pool broken never ran: it waits for the fresh pool.
        alone = False
        while batches:
            window, batches = (batches[:1], batches[1:]) if alone else (batches, [])
            submitted: dict[futures.Future[Any], list[dict[str, Any]]] = {}
            unsent: list[list[dict[str, Any]]] = []
            for batch in window:
                job = (self.toml, batch, dataset, name, self.scoring, self.reuse, self.alone)
                if not unsent:
                    try:
                        future = self.pool.submit(call_relaying_warnings, _evaluate_job, *job)
                        submitted[future] = batch
                        continue
                    except BrokenProcessPool:
                        if self.executor != "process":
                            raise
                unsent.append(batch)
            broken: list[list[dict[str, Any]]] = []
            for future in futures.as_completed(submitted):
                try:
                    counts, cost, failed = relay(future.result(), self.shown)
                except BrokenProcessPool:
                    if self.executor != "process":
                        raise
                    broken.append(submitted[future])
                    continue
                except Exception as error:
                    if not runner.killed_dask_worker(error):
                        raise
                    # Dask retried the batch on other workers itself, and the cluster
                    # goes on: its configurations are tried one by one, in parallel
                    killed = submitted[future]
                    if len(killed) == 1:
                        self._log_died(sequence, killed[0])
                    else:
                        batches += [[config] for config in killed]
                    continue
                _warn_failed(name, submitted[future], failed)
                self._log(name, submitted[future], counts, cost)
            if broken or unsent:
                self.release()
                self.pool, _, self.release = runner.make_executor(self.executor, self.jobs)
                for batch in broken:
                    if alone and len(batch) == 1:  # one configuration, dead by itself
                        self._log_died(sequence, batch[0])
                    else:
                        batches = [[config] for config in batch] + batches
                batches = unsent + batches
                alone = alone or bool(broken)

    def _log_died(self, sequence: Any, config: dict[str, Any]) -> None:
        import warnings

        truth = sequence.ground_truth
        boxes = sum(len(truth.for_frame(i)) for i in range(truth.num_frames)) if truth else 0
        warnings.warn(
            f"{sequence.name}: configuration {config} killed its worker process (a crash "
            "inside a stage, or the out-of-memory killer); it is scored as a run that "
            "produced nothing: every box missed",
            stacklevel=2,
        )
        self._log(sequence.name, [config], [(0, 0, boxes)], float("nan"))

    def _log(
        self,
        name: str,
        batch: list[dict[str, Any]],
        counts: list[tuple[int, int, int]],
        cost: float,
    ) -> None:
        for config, (tp, fp, fn) in zip(batch, counts, strict=True):
            scores = DetectionCounts(tp, fp, fn)
            self.log.add(
                {
                    "key": _config_key(name, config),
                    "sequence": name,
                    **config,
                    "precision": scores.precision,
                    "recall": scores.recall,
                    "f1": scores.f1,
                    "tp": tp,
                    "fp": fp,
                    "fn": fn,
                    "seconds": cost,
                }
            )
            if self.progress is not None:
                self.progress(len(self.log.rows), self.total)


def _objective_values(rows: Sequence[Mapping[str, Any]], objectives: Sequence[str]) -> np.ndarray:
    return np.array([[float(r[o]) for o in objectives] for r in rows], np.float64).reshape(
        len(rows), len(objectives)
    )


def _hypervolume_bound(values: np.ndarray, directions: Sequence[str]) -> np.ndarray:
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
        frame[name] = _numeric_column(frame[name], path, lines)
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
        if sorted(config) != sorted(keys):
            raise UsageError(
                f"{path}:{line}: its configuration has {', '.join(sorted(config))}, but this "
                f"method's [space] has {', '.join(sorted(keys))}"
            )
        by_sequence.setdefault(row["sequence"], []).append({**row, "_config": config})
    directions = [OBJECTIVE_DIRECTIONS[o] for o in objectives]
    fronts = {}
    for name, members in by_sequence.items():
        mask = pareto_mask(_objective_values(members, objectives), directions)
        fronts[name] = [m["_config"] for m, keep in zip(members, mask, strict=True) if keep]
    return fronts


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
    *,
    seed: int,
    done: Exploration,
    surrogate: str | None = None,
    patience: int | None = None,
    prefetch: Callable[[list[int]], None] | None = None,
    batch: int = 1,
) -> Exploration:
    if strategy == "random":
        return random_search(features, objective, budget, seed=seed, done=done, prefetch=prefetch)
    if strategy == "sherlock":
        extra: dict[str, Any] = {}
        if surrogate is not None:
            kinds = [kind.strip() for kind in surrogate.split(",")]
            if len(kinds) not in (1, len(directions)) or any(
                kind not in get_args(Surrogate) for kind in kinds
            ):
                raise UsageError(
                    f"--surrogate {surrogate!r}: choose from {', '.join(get_args(Surrogate))}, "
                    f"or one per objective ({len(directions)}), comma-separated"
                )
            extra["surrogate"] = kinds[0] if len(kinds) == 1 else tuple(kinds)
        if patience is not None:
            extra["patience"] = patience
        if prefetch is not None:
            extra["prefetch"] = prefetch
        if batch > 1:
            extra["batch"] = batch
        return sherlock(features, objective, directions, budget, seed=seed, done=done, **extra)
    raise UsageError(f"unknown strategy {strategy!r}: grid, random or sherlock")


def _draw_front(axis: Any, front: np.ndarray, directions: Sequence[str], label: str) -> None:
    """The front's points joined as the boundary of what they dominate: a staircase
    (for precision and recall, the step curve whose area is the AP), not straight
    segments, which would pass through trade-offs that no configuration reaches."""
    order = np.argsort(front[:, 0], kind="stable")
    where = "pre" if directions[0] == "max" else "post"
    axis.step(front[order, 0], front[order, 1], where=where, c="tab:red", label=label)
    axis.scatter(front[:, 0], front[:, 1], s=28, c="tab:red", zorder=3)


def _recall_on_x(
    labels: Sequence[str], directions: Sequence[str], *arrays: np.ndarray
) -> tuple[list[str], list[str], list[np.ndarray]]:
    """Precision and recall are drawn with recall on x, as in the thesis's figures and
    ``run``'s precision-recall plot; any other objectives in their given order."""
    order = list(range(len(labels)))
    if list(labels[:2]) == ["precision", "recall"]:
        order[:2] = [1, 0]
    return (
        [labels[i] for i in order],
        [directions[i] for i in order],
        [a[:, order] if a.ndim == 2 and a.shape[1] == len(order) else a for a in arrays],
    )


def _plot(
    path: Path,
    values: np.ndarray,
    front: np.ndarray,
    labels: Sequence[str],
    directions: Sequence[str],
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels, directions, (values, front) = _recall_on_x(labels, directions, values, front)
    figure, axis = plt.subplots(figsize=(5.6 if values.shape[1] == 3 else 5, 4.5))
    if values.shape[1] == 3:
        # the first two objectives, the third as colour; the front (of all three)
        # outlined: projected, it is not a curve
        shown = axis.scatter(values[:, 0], values[:, 1], s=12, c=values[:, 2], label="samples")
        figure.colorbar(shown, ax=axis, label=labels[2])
        axis.scatter(
            front[:, 0],
            front[:, 1],
            s=40,
            facecolors="none",
            edgecolors="tab:red",
            label="Pareto front (all three)",
        )
    else:
        axis.scatter(values[:, 0], values[:, 1], s=10, c="0.6", label="samples")
        _draw_front(axis, front, directions, "Pareto front")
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
    max_size: float | None = None,
    objectives: Sequence[str] = ("precision", "recall"),
    reference: Path | None = None,
    transfer: Path | None = None,
    executor: str = "local",
    jobs: int = 1,
    surrogate: str | None = None,
    patience: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    batch: int | None = None,
) -> dict[str, Any]:
    """Explore ``method``'s ``[space]`` on every sequence of ``datasets``.

    ``batch``: configurations sherlock proposes per step, scored together (default
    ``jobs``, so that a pool has one for each worker). The samples depend on it,
    not on the executor: a batch of 2 in process equals a batch of 2 on a pool.

    With ``transfer`` (an earlier run's ``samples.csv``), each of its sequences'
    Pareto configurations is also scored on every sequence here, and placed against
    that sequence's own front (``transfer.csv``, thesis Figure 5.2).
    """
    keys = list(method.spec.space)
    if not keys:
        raise UsageError(f"method {method.name!r} has no [space] to explore")
    objectives = parse_objectives(objectives)
    directions = [OBJECTIVE_DIRECTIONS[o] for o in objectives]
    _check_sherlock_objectives(strategy, objectives, "--objectives")
    references = read_reference(reference, objectives) if reference is not None else {}
    transferred = read_transfer(transfer, keys, objectives) if transfer is not None else {}
    configs = space_grid(method)
    features = _features(configs, keys)
    size = len(configs)
    chosen = parse_budget(budget, size)
    _warn_partial_grid(strategy, chosen, size)
    columns = ["key", "sequence", *keys, "precision", "recall", "f1", "tp", "fp", "fn", "seconds"]
    log = SampleLog(out / "samples.csv", columns)
    scoring = (protocol, max_size)
    manifest = Manifest(out, method, scoring, "seconds" in objectives, len(log.rows))
    log.on_add = manifest.scored
    batch = batch if batch is not None else jobs
    summary: dict[str, Any] = {
        "method": method.name,
        "strategy": strategy,
        "space": size,
        "budget": chosen,
        "seed": seed,
        "objectives": dict(zip(objectives, directions, strict=True)),
        "knobs": keys,
        "protocol": protocol,
        "max_size": max_size,
        "sequences": {},
    }
    if strategy == "sherlock":
        summary["batch"] = batch  # the samples depend on it: what repeats this run
        summary["surrogate"] = surrogate or DEFAULT_SURROGATE  # so do the models
    _write_summary(out, summary, complete=False)  # not an earlier run's, if this one stops
    transfer_rows: list[dict[str, Any]] = []
    evaluator = _Evaluator(
        method,
        log,
        scoring=scoring,
        executor=executor,
        jobs=jobs,
        progress=progress,
        total=chosen,
        alone="seconds" in objectives,
    )
    try:
        for spec in datasets:
            for sequence in open_dataset(spec).sequences():
                name = sequence.name
                manifest.sequence(name, spec)

                def objective(index: int, spec: str = spec, seq: Any = sequence) -> list[float]:
                    evaluator.measure(spec, seq, [configs[index]])
                    row = log.rows[_config_key(seq.name, configs[index])]
                    return [float(row[o]) for o in objectives]

                def prefetch(picked: list[int], spec: str = spec, seq: Any = sequence) -> None:
                    # with a pool, samples known in advance are scored as parallel
                    # batches; in process they are scored (and logged) one by one
                    evaluator.measure(spec, seq, [configs[i] for i in picked])

                if strategy == "grid":
                    indices = list(range(size))[:chosen]
                    evaluator.measure(spec, sequence, [configs[i] for i in indices])
                else:
                    run = _explore(
                        strategy,
                        features,
                        objective,
                        directions,
                        chosen,
                        seed=seed,
                        done=Exploration(),
                        surrogate=surrogate,
                        patience=patience,
                        prefetch=None if evaluator.inline else prefetch,
                        batch=batch,
                    )
                    indices = run.indices
                rows = [log.rows[_config_key(name, configs[i])] for i in indices]
                values = _objective_values(rows, objectives)
                mask = pareto_mask(values, directions)
                front = values[mask]
                pr = _objective_values(rows, ["precision", "recall"])
                entry: dict[str, Any] = {
                    "samples": len(rows),
                    "pareto_points": int(mask.sum()),
                    "ap": average_precision(pr[pareto_mask(pr, ["max", "max"])]),
                    "best_f1": max(float(r["f1"]) for r in rows),
                    "best_f1_configuration": _best_f1_configuration(rows, keys),
                }
                if len(objectives) == 2:
                    entry["hypervolume"] = hypervolume_2d(
                        front, directions, _hypervolume_bound(values, directions)
                    )
                known = references.get(name, references.get(None))
                if known is not None:
                    entry["adrs"] = adrs(known, front, directions)
                elif references:
                    import warnings

                    listed = ", ".join(repr(str(k)) for k in references)
                    warnings.warn(
                        f"--reference {reference}: no front for sequence {name!r} (it has "
                        f"fronts for {listed}); no ADRS for it",
                        stacklevel=2,
                    )
                _write_rows(
                    out / f"pareto-{name}.csv",
                    columns,
                    [r for r, k in zip(rows, mask, strict=True) if k],
                )
                if len(objectives) in (2, 3):
                    _plot(out / f"pareto-{name}.png", values, front, objectives, directions)
                if transferred:
                    entry["transfer"] = _transfer_to(
                        evaluator,
                        spec,
                        sequence,
                        transferred,
                        front,
                        objectives,
                        transfer_rows,
                        keys,
                    )
                summary["sequences"][name] = entry
                _write_summary(out, summary, complete=False)  # kept if the tune stops
                if transferred and len(objectives) == 2:
                    _plot_transfer(
                        out / f"transfer-{name}.png",
                        values,
                        front,
                        transfer_rows,
                        name,
                        objectives,
                        directions,
                    )
    finally:
        evaluator.close()
    if transferred:
        _write_rows(
            out / "transfer.csv",
            ["source", "target", *keys, *objectives, "distance"],
            transfer_rows,
        )
    _write_summary(out, summary, complete=True)
    return summary


def _write_summary(out: Path, summary: dict[str, Any], *, complete: bool) -> None:
    """``summary.json`` with the mAP of the sequences done so far; ``complete`` is
    false until every sequence is (a tune stopped on its second sequence leaves the
    first one's summary, not an earlier run's)."""
    aps = [s["ap"] for s in summary["sequences"].values()]
    summary["map"] = float(np.mean(aps)) if aps else math.nan
    summary["complete"] = complete
    temporary = out / ".summary.json.tmp"
    temporary.write_text(strict_json.dumps(summary, indent=2), encoding="utf-8")
    temporary.replace(out / "summary.json")


def _best_f1_configuration(
    rows: Sequence[Mapping[str, Any]], keys: Sequence[str]
) -> dict[str, Any]:
    """The configuration of the sample with the highest F1 (the first of any tie), in
    the order of the space's knobs, with the values its sample key holds (typed, not
    read back from the CSV's text)."""
    best = max(rows, key=lambda row: float(row["f1"]))
    config = json.loads(best["key"])[1]
    return {key: config[key] for key in keys}


def _write_rows(path: Path, columns: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def _transfer_to(
    evaluator: _Evaluator,
    spec: str,
    sequence: Any,
    transferred: dict[str, list[dict[str, Any]]],
    own_front: np.ndarray,
    objectives: Sequence[str],
    out_rows: list[dict[str, Any]],
    keys: Sequence[str],
) -> dict[str, Any]:
    """Score other sequences' Pareto configurations here; how far from the own front."""
    directions = [OBJECTIVE_DIRECTIONS[o] for o in objectives]
    report = {}
    for source, configs in transferred.items():
        evaluator.measure(spec, sequence, configs)
        rows = [evaluator.log.rows[_config_key(sequence.name, c)] for c in configs]
        values = _objective_values(rows, objectives)
        distance = distance_to_front(values, own_front, directions)
        for config, row, d in zip(configs, rows, distance, strict=True):
            out_rows.append(
                {
                    "source": source,
                    "target": sequence.name,
                    **config,
                    **{o: row[o] for o in objectives},
                    "distance": float(d),
                }
            )
        landed = values[pareto_mask(values, directions)]
        report[source] = {
            "configurations": len(configs),
            "on_own_front": int(np.sum(distance <= 1e-12)),
            "median_distance": float(np.median(distance)),
            "max_distance": float(distance.max()),
            # ADRS of the own front approximated by the transferred configurations
            "adrs": adrs(own_front, landed, directions),
        }
    return report


def _plot_transfer(
    path: Path,
    values: np.ndarray,
    front: np.ndarray,
    transfer_rows: list[dict[str, Any]],
    target: str,
    labels: Sequence[str],
    directions: Sequence[str],
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels, directions, (values, front) = _recall_on_x(labels, directions, values, front)
    figure, axis = plt.subplots(figsize=(5, 4.5))
    axis.scatter(values[:, 0], values[:, 1], s=10, c="0.7", label="samples")
    _draw_front(axis, front, directions, "own front")
    sources = sorted({r["source"] for r in transfer_rows if r["target"] == target})
    for number, source in enumerate(sources):
        colour = f"C{number % 10}"
        mine = [r for r in transfer_rows if r["target"] == target and r["source"] == source]
        axis.scatter(
            [float(r[labels[0]]) for r in mine],
            [float(r[labels[1]]) for r in mine],
            marker="x",
            color=colour,
            label=f"front of {source}",
        )
    axis.set_xlabel(labels[0])
    axis.set_ylabel(labels[1])
    axis.set_title(f"on {target}")
    axis.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def read_table(path: Path) -> tuple[Any, list[int]]:
    """A table of samples (CSV with a header line), and the file line of each row.

    Blank lines are skipped; a row with another number of fields than the header, a
    file that is not UTF-8 text or has no rows is a :class:`DataError` naming the
    file (and the line). Every field is text: :func:`_numeric_column` makes the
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


def _numeric_column(column: Any, path: Path, lines: list[int]) -> Any:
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
    surrogate: str | None = None,
    patience: int | None = None,
) -> dict[str, Any]:
    """Explore a table of precomputed samples (a lookup objective); ADRS to its exact front."""
    objectives = [*minimise, *maximise]
    both = sorted(set(minimise) & set(maximise))
    if both or len(set(objectives)) != len(objectives):
        raise UsageError(
            f"--minimise/--maximise: {', '.join(both)} cannot be both minimised and maximised"
            if both
            else f"--minimise/--maximise: an objective named twice in {objectives}"
        )
    _check_sherlock_objectives(strategy, objectives, "--minimise/--maximise")
    if (out / "tune.json").is_file():  # its samples.csv would be overwritten
        raise UsageError(
            f"--out {out} holds a method's tune (tune.json): its samples are not a "
            "table's. Use another --out"
        )
    frame, lines = read_table(table)
    patterns = [p.strip() for p in knobs.split(",")]
    knob_columns = [c for c in frame.columns if any(fnmatch.fnmatch(c, p) for p in patterns)]
    missing = [c for c in objectives if c not in frame.columns]
    if not knob_columns or missing:
        raise UsageError(
            f"{table}: knobs {knobs!r} match {knob_columns or 'no column'}; missing objective "
            f"columns {missing}; columns are {', '.join(frame.columns)}"
        )
    for column in [*knob_columns, *objectives]:
        frame[column] = _numeric_column(frame[column], table, lines)
    directions = ["min"] * len(minimise) + ["max"] * len(maximise)
    values = frame[objectives].to_numpy(np.float64)
    raw = frame[knob_columns].to_numpy(np.float64)
    features = np.log(raw) if np.all(raw > 0) else raw
    size = len(frame)
    chosen = parse_budget(budget, size)
    _warn_partial_grid(strategy, chosen, size)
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
            seed=seed,
            done=Exploration(),
            surrogate=surrogate,
            patience=patience,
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
        "knobs": knob_columns,
        "samples": len(run.indices),
        "pareto_points": int(front_mask.sum()),
        "reference_points": len(reference),
        "adrs": adrs(reference, found[front_mask], directions),
        "explorer_seconds_per_sample": overhead,
        "complete": True,  # a lookup: written once, at the end
    }
    if strategy in ("random", "sherlock"):
        summary["seed"] = seed
    if strategy == "sherlock":
        summary["surrogate"] = surrogate or DEFAULT_SURROGATE
    if len(objectives) == 2:
        bound = values.max(axis=0) * np.where(np.array(directions) == "min", 1.1, 0.0)
        summary["hypervolume"] = hypervolume_2d(found[front_mask], directions, bound)
    if len(objectives) in (2, 3):
        _plot(out / "pareto.png", found, found[front_mask], objectives, directions)
    (out / "summary.json").write_text(strict_json.dumps(summary, indent=2), encoding="utf-8")
    return summary
