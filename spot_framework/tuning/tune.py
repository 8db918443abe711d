"""``spot-bench tune``: explore a method's ``[space]`` (or a table of samples).

Outputs under ``--out``: ``samples.csv`` (every configuration tried, its scores and
its cost; appended as samples finish, so a restarted run never computes a sample
twice), ``pareto.csv``, ``summary.json`` (AP per sequence, mAP, hypervolume, ADRS when
a reference front is known), ``pareto.png``, and ``tune.json`` (what the scores depend
on besides the configuration: a rerun that differs there is refused, see
:class:`~spot_framework.tuning.log.Manifest`).

This module is the orchestration of a method's tune; each concern it uses has its
own module: the sample log and manifest (:mod:`.log`), the evaluator and its pool
(:mod:`.evaluator`), reference fronts and transfer files (:mod:`.references`), the
plots (:mod:`.plots`), the strategies and budgets (:mod:`.explorers`), and the table
explorer (:mod:`.table`).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from spot_framework import strict_json
from spot_framework.datasets.opening import open_dataset, refuse_unlabelled
from spot_framework.errors import DataError, UsageError
from spot_framework.files import atomic_open, atomic_write, locked, sweep_temporaries
from spot_framework.jobs import Execution
from spot_framework.methods import Method, space_grid
from spot_framework.scoring.ap import average_precision
from spot_framework.scoring.settings import Scoring
from spot_framework.tuning.evaluator import Evaluator
from spot_framework.tuning.explorers import (
    check_sherlock_objectives,
    explore,
    knob_features,
    parse_budget,
    warn_partial_grid,
)
from spot_framework.tuning.log import (
    Manifest,
    SampleLog,
    config_key,
    objective_directions,
    parse_objectives,
    sample_columns,
)
from spot_framework.tuning.pareto import adrs, hypervolume_2d, pareto_mask
from spot_framework.tuning.plots import plot_front, plot_transfer
from spot_framework.tuning.references import (
    distance_to_front,
    hypervolume_bound,
    objective_values,
    read_reference,
    read_transfer,
)
from spot_framework.tuning.settings import DEFAULT_SURROGATE, ExplorerSettings, TuneTargets


def tune_method(
    method: Method,
    datasets: list[str],
    *,
    out: Path,
    explorer: ExplorerSettings = ExplorerSettings(),
    targets: TuneTargets = TuneTargets(),
    scoring: Scoring = Scoring(),
    execution: Execution = Execution(),
    progress: Callable[[int, int, str | None], None] | None = None,
) -> dict[str, Any]:
    """Explore ``method``'s ``[space]`` on every sequence of ``datasets`` into ``out``.

    ``explorer``: the strategy, budget and seed (and sherlock's batch, surrogate,
    patience and candidate pool); ``targets``: the objectives, a reference front, an
    earlier tune to transfer; ``scoring``: the protocol and size limit (a tune has no
    MOT threshold: it counts detections only); ``execution``: where the samples are
    scored. ``progress(done, total, note)`` is told of each sample (``note``: the best
    F1 so far).

    With ``targets.transfer`` (an earlier run's ``samples.csv``), each of its
    sequences' Pareto configurations is also scored on every sequence here, and placed
    against that sequence's own front (``transfer.csv``, thesis Figure 5.2).
    """
    strategy, budget, seed = explorer.strategy, explorer.budget, explorer.seed
    surrogate, pool = explorer.surrogate, explorer.pool
    reference, transfer = targets.reference, targets.transfer
    protocol, max_size = scoring.protocol, scoring.max_size
    keys = list(method.spec.space)
    if not keys:
        raise UsageError(f"method {method.name!r} has no [space] to explore")
    objectives = parse_objectives(targets.objectives)
    directions = [objective_directions()[o] for o in objectives]
    check_sherlock_objectives(strategy, objectives, "--objectives")
    references = read_reference(reference, objectives) if reference is not None else {}
    transferred = read_transfer(transfer, keys, objectives) if transfer is not None else {}
    configs = space_grid(method)
    defaults = default_configuration(method, keys)
    features = knob_features(configs, keys)
    size = len(configs)
    chosen = parse_budget(budget, size)
    warn_partial_grid(strategy, chosen, size)
    refuse_unlabelled(datasets, "a tune")
    with locked(out, "tune"):  # every option checked: a second tune on out is refused
        sweep_temporaries(out)  # what a killed command left half-written
        columns = sample_columns(keys)
        log = SampleLog(out / "samples.csv", columns)
        counted = (protocol, max_size)  # what a tune's counts depend on
        manifest = Manifest(out, method, counted, "seconds" in objectives, len(log.rows))
        log.on_add = manifest.scored
        batch = explorer.batch_for(execution.jobs)
        pooled = explorer.pooled(size)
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
        # an exploration depends on these alone (and on the scores, which the log keeps):
        # a resumed tune with the same ones reuses each finished sequence's samples
        # without replaying the explorer (for sherlock, a model fit per step)
        fingerprint = explorer.fingerprint(
            samples=chosen,
            batch=batch,
            objectives=list(objectives),
            space=method.spec.space,
            size=size,
        )
        explored = _read_explored(out)
        if strategy == "sherlock":
            summary["batch"] = batch  # the samples depend on it: what repeats this run
            summary["surrogate"] = surrogate or DEFAULT_SURROGATE  # so do the models
            if pooled:
                summary["pool"] = pool  # and, on a space larger than it, the pool
        _write_summary(out, summary, complete=False)  # not an earlier run's, if this one stops
        transfer_rows: list[dict[str, Any]] = []
        evaluator = Evaluator(
            method,
            log,
            scoring=counted,
            execution=execution,
            progress=progress,
            total=chosen + 1,  # the defaults first
            alone="seconds" in objectives,
        )
        try:
            for spec in datasets:
                for sequence in open_dataset(spec).sequences():
                    name = sequence.name
                    manifest.sequence(name, spec)

                    def objective(index: int, spec: str = spec, seq: Any = sequence) -> list[float]:
                        evaluator.measure(spec, seq, [configs[index]])
                        row = log.rows[config_key(seq.name, configs[index])]
                        return _objective_numbers(row, objectives, seq.name)

                    def prefetch(picked: list[int], spec: str = spec, seq: Any = sequence) -> None:
                        # with a pool, samples known in advance are scored as parallel
                        # batches; in process they are scored (and logged) one by one
                        evaluator.measure(spec, seq, [configs[i] for i in picked])

                    # sample 0: the method's defaults, whether or not the space holds them
                    evaluator.measure(spec, sequence, [defaults])
                    recorded = explored.get(name, {})
                    if strategy == "grid":
                        indices = list(range(size))[:chosen]
                        evaluator.measure(spec, sequence, [configs[i] for i in indices])
                    elif recorded.get("fingerprint") == fingerprint and all(
                        config_key(name, configs[i]) in log.rows for i in recorded["indices"]
                    ):  # explored before with the same settings, every sample logged
                        indices = list(recorded["indices"])
                    else:
                        run = explore(
                            explorer,
                            features,
                            objective,
                            directions,
                            chosen,
                            prefetch=None if evaluator.execution.inline else prefetch,
                            batch=batch,
                        )
                        indices = run.indices
                        explored[name] = {"fingerprint": fingerprint, "indices": list(indices)}
                        _write_explored(out, explored)
                    rows = [log.rows[config_key(name, configs[i])] for i in indices]
                    first = log.rows[config_key(name, defaults)]
                    if first not in rows:  # sample 0: the defaults are one of the samples
                        rows = [first, *rows]
                    values = objective_values(rows, objectives)
                    mask = pareto_mask(values, directions)
                    front = values[mask]
                    pr = objective_values(rows, ["precision", "recall"])
                    entry: dict[str, Any] = {
                        "samples": len(rows),
                        "pareto_points": int(mask.sum()),
                        "ap": average_precision(pr[pareto_mask(pr, ["max", "max"])]),
                        "best_f1": max(float(r["f1"]) for r in rows),
                        "best_f1_configuration": _best_f1_configuration(rows, keys),
                        "defaults": _defaults_entry(log, name, defaults, objectives, method),
                        "at_edge": _at_edge(_best_f1_configuration(rows, keys), method),
                    }
                    if len(objectives) == 2:
                        entry["hypervolume"] = hypervolume_2d(
                            front, directions, hypervolume_bound(values, directions)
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
                        plot_front(
                            out / f"pareto-{name}.png",
                            values,
                            front,
                            objectives,
                            directions,
                            defaults=objective_values(
                                [log.rows[config_key(name, defaults)]], objectives
                            ),
                        )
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
                        plot_transfer(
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


def _objective_numbers(row: Mapping[str, Any], objectives: Sequence[str], name: str) -> list[float]:
    """A sample's objectives as numbers; one without a value (a plugin's metric that
    returned ``None``) is an error that names it, not a number the explorer guesses."""
    missing = [o for o in objectives if row.get(o) in (None, "")]
    if missing:
        raise DataError(
            f"{name}: sample {row['key']} has no value of the objective "
            f"{', '.join(missing)} (its metric returned none for this configuration); a "
            "tune objective needs a number for every sample: choose another objective, "
            "or have the metric return one"
        )
    return [float(row[o]) for o in objectives]


def _read_explored(out: Path) -> dict[str, Any]:
    """``explored.json``: each finished sequence's samples, in the explorer's order."""
    path = out / "explored.json"
    if not path.is_file():
        return {}
    try:
        document: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError:
        return {}  # a damaged record costs a replay, nothing else
    return document


def _write_explored(out: Path, explored: Mapping[str, Any]) -> None:
    atomic_write(out / "explored.json", strict_json.dumps(explored))


def _write_summary(out: Path, summary: dict[str, Any], *, complete: bool) -> None:
    """``summary.json`` with the mAP of the sequences done so far; ``complete`` is
    false until every sequence is (a tune stopped on its second sequence leaves the
    first one's summary, not an earlier run's)."""
    aps = [s["ap"] for s in summary["sequences"].values()]
    summary["map"] = float(np.mean(aps)) if aps else math.nan
    summary["complete"] = complete
    atomic_write(out / "summary.json", strict_json.dumps(summary, indent=2))


def _best_f1_configuration(
    rows: Sequence[Mapping[str, Any]], keys: Sequence[str]
) -> dict[str, Any]:
    """The configuration of the sample with the highest F1 (the first of any tie), in
    the order of the space's knobs, with the values its sample key holds (typed, not
    read back from the CSV's text)."""
    best = max(rows, key=lambda row: float(row["f1"]))
    config = json.loads(best["key"])[1]
    return {key: config[key] for key in keys if key in config}  # the defaults leave some


def scaled_knobs(method: Method) -> set[str]:
    """The knobs of ``method``'s ``[space]`` that its ``[scale]`` names: their defaults
    follow each sequence's object size (a value set explicitly would not)."""
    scale = method.spec.scale
    if scale is None:
        return set()
    return set(method.spec.space) & {*scale.lengths, *scale.areas}


def default_configuration(method: Method, keys: Sequence[str]) -> dict[str, Any]:
    """The method's own value of each knob of its space (its defaults), as the space's
    grid writes it where the grid holds it (15, not 15.0: one sample, one key).

    A knob the method's ``[scale]`` names is left out: set, its value would be
    absolute, and the defaults' sample would not be the method a run gives (which
    takes that knob's value for the sequence's object size)."""
    values = {}
    left = scaled_knobs(method)
    for key in keys:
        if key in left:
            continue
        kind, _, field = key.partition(".")
        value = getattr(method.stage(kind).config, field)  # type: ignore[arg-type]
        values[key] = next((v for v in method.spec.space[key].grid() if v == value), value)
    return values


def _defaults_entry(
    log: SampleLog,
    name: str,
    defaults: Mapping[str, Any],
    objectives: Sequence[str],
    method: Method,
) -> dict[str, Any]:
    """The defaults' scores on a sequence, and whether the space holds them."""
    row = log.rows[config_key(name, defaults)]
    scores = {o: float(row[o]) for o in dict.fromkeys([*objectives, "precision", "recall", "f1"])}
    space = method.spec.space
    held = all(value in space[key].grid() for key, value in defaults.items())
    entry = {"configuration": dict(defaults), **scores, "in_space": held}
    left = sorted(scaled_knobs(method))
    if left:  # not set: the [scale]'s values for the sequence's object size, as a run's
        entry["scaled"] = left
    return entry


def _at_edge(configuration: Mapping[str, Any], method: Method) -> list[str]:
    """The knobs whose value in ``configuration`` is the first or last of its range in
    the space, where one more step would still be a valid setting (an optimum there
    may lie beyond the space; one at the option's own bound cannot)."""
    edges = []
    for key, param in method.spec.space.items():
        grid = param.grid()
        value = configuration.get(key)
        numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in grid)
        if len(grid) < 2 or not numeric or value not in (grid[0], grid[-1]):
            continue
        beyond = 2 * grid[0] - grid[1] if value == grid[0] else 2 * grid[-1] - grid[-2]
        kind, _, field = key.partition(".")
        config = method.stage(kind).config  # type: ignore[arg-type]
        try:
            type(config).model_validate(config.model_dump() | {field: beyond})
        except ValueError:  # pydantic's ValidationError: the option's own bound
            continue
        edges.append(key)
    return edges


def _write_rows(path: Path, columns: Sequence[str], rows: Sequence[Mapping[str, Any]]) -> None:
    with atomic_open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def _transfer_to(
    evaluator: Evaluator,
    spec: str,
    sequence: Any,
    transferred: dict[str, list[dict[str, Any]]],
    own_front: np.ndarray,
    objectives: Sequence[str],
    out_rows: list[dict[str, Any]],
    keys: Sequence[str],
) -> dict[str, Any]:
    """Score other sequences' Pareto configurations here; how far from the own front."""
    directions = [objective_directions()[o] for o in objectives]
    report = {}
    for source, configs in transferred.items():
        evaluator.measure(spec, sequence, configs)
        rows = [evaluator.log.rows[config_key(sequence.name, c)] for c in configs]
        values = objective_values(rows, objectives)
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
