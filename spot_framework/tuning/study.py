"""``spot-bench study``: every method scored at its defaults and tuned with one budget,
with the held-out score a user can expect on a new video.

For each method and dataset, under ``--out``:

- ``tunes/METHOD/DATASET/``: the method's tune on the dataset (:func:`tune_method`,
  its ``samples.csv``, fronts and ``summary.json``), every method with the same number
  of samples per sequence (the whole grid when its space is smaller);
- ``tunes/METHOD/DATASET/study-samples.csv``: the defaults, and each sequence's
  best-F1 configuration, scored on every sequence of the dataset;
- ``tunes/METHOD/DATASET/study-tracks.json``: the tracking scores (HOTA, MOTA, IDF1)
  of each sequence's defaults, tuned and held-out configurations, from full runs (a
  tune counts detections only).

The held-out score of a sequence is that of the configuration chosen *without it*:
among the defaults and the best-F1 configurations of the dataset's other sequences,
the one with the best mean F1 over those other sequences. Nothing of the held-out
sequence's ground truth enters the choice (its own tune is not a candidate, and its
scores are not in the mean). A dataset of one sequence has no held-out score.

Outputs: ``study.json`` (strict JSON), ``study.csv`` (one row per method, dataset and
sequence) and ``report.md`` with ``study.png``; ``spot-bench report`` rebuilds the
report from ``study.json``. Every score is kept where ``tune`` keeps its samples, so
a study stopped and restarted recomputes nothing it finished.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from spot_framework import SCORING_VERSION, strict_json
from spot_framework.datasets.base import has_ground_truth
from spot_framework.datasets.opening import open_dataset
from spot_framework.errors import UsageError
from spot_framework.files import atomic_write, locked, sweep_temporaries
from spot_framework.jobs import Execution, Job, JobExecutor
from spot_framework.methods import Method, space_size
from spot_framework.scoring.settings import Scoring
from spot_framework.specs import parse_sweep, with_option
from spot_framework.tuning.evaluator import Evaluator
from spot_framework.tuning.log import SampleLog, config_key, sample_columns
from spot_framework.tuning.settings import ExplorerSettings, StudySettings
from spot_framework.tuning.study_lines import (
    ROLES,
    comparisons,
    dataset_lines,
    interval_of,
    mean_of,
    track_scores,
)
from spot_framework.tuning.tune import scaled_knobs, tune_method

STRATEGIES = ("sherlock", "random", "grid")


def default_configuration(method: Method) -> dict[str, Any]:
    """The method's own values of the knobs of its ``[space]``, less those its
    ``[scale]`` names (left to follow each sequence's object size, as in a run)."""
    config = {}
    left = scaled_knobs(method)
    for key in method.spec.space:
        if key in left:
            continue
        kind, _, field = key.partition(".")
        config[key] = getattr(method.stage(kind).config, field)  # type: ignore[arg-type]
    return config


def sweep_specs(datasets: Sequence[str], sweeps: Sequence[str]) -> list[tuple[str, str, str]]:
    """``(spec, key, value)`` for each dataset and each ``KEY=V1,V2,...`` value (the
    dataset itself, with empty key and value, when there is no sweep)."""
    if not sweeps:
        return [(spec, "", "") for spec in datasets]
    out = []
    for sweep in sweeps:
        key, values = parse_sweep(sweep)
        for spec in datasets:
            out += [(with_option(spec, key, value), key, value) for value in values]
    return out


def choose_heldout(
    f1: Mapping[str, Mapping[str, float]],
    candidates: Mapping[str, Sequence[str]],
    sequences: Sequence[str],
    held_out: str,
) -> str | None:
    """The candidate chosen for ``held_out`` without it.

    ``f1[candidate][sequence]``: each candidate's F1 on each sequence; ``candidates``:
    where each came from (``"defaults"``, or the sequences whose tunes found it). Among
    the candidates that something other than ``held_out``'s own tune found, the best
    mean F1 over the other sequences (ties: the first in ``candidates``' order, the
    defaults first). None when there is no other sequence.
    """
    others = [s for s in sequences if s != held_out]
    if not others:
        return None
    best, best_mean = None, -np.inf
    for candidate, sources in candidates.items():
        if all(source == held_out for source in sources):
            continue
        mean = float(np.mean([f1[candidate][s] for s in others]))
        if mean > best_mean:
            best, best_mean = candidate, mean
    return best


def check_study_options(
    methods: Sequence[Method],
    datasets: Sequence[str],
    *,
    budget: int,
    strategy: str,
    sweeps: Sequence[str] = (),
    groups: Sequence[tuple[str, str]] = (),
) -> None:
    """Refuse a study's bad options (a usage error) before anything is written."""
    if strategy not in STRATEGIES:
        raise UsageError(f"--strategy {strategy!r}: choose one of {', '.join(STRATEGIES)}")
    if budget < 0:
        raise UsageError(f"--budget {budget}: a number of samples, 0 or more")
    names = [m.name for m in methods]
    if len(set(names)) != len(names):
        raise UsageError(f"--methods names a method twice: {', '.join(names)}")
    sweep_specs(datasets, sweeps)  # raises on a sweep written wrongly
    check_groups(datasets, groups, sweeps)


def check_groups(
    datasets: Sequence[str], groups: Sequence[tuple[str, str]], sweeps: Sequence[str] = ()
) -> None:
    """Groups name each dataset of the study once, and there are two or more."""
    if not groups:
        return
    if sweeps:
        raise UsageError("--group and --sweep together: a sweep's values are not groups")
    named: dict[str, str] = {}
    for group, spec in groups:
        if not group:
            raise UsageError(f"--group ={spec}: give the group a name (NAME=DATASET)")
        if spec not in datasets:
            raise UsageError(
                f"--group {group}={spec}: not one of the study's --datasets ({', '.join(datasets)})"
            )
        if spec in named and named[spec] != group:
            raise UsageError(f"--group: {spec} is in two groups ({named[spec]}, {group})")
        named[spec] = group
    missing = [spec for spec in datasets if spec not in named]
    if missing:
        raise UsageError(f"--group: every dataset needs a group; {', '.join(missing)} has none")
    if len(set(named.values())) < 2:
        raise UsageError("--group: held out across groups needs two groups or more")


def run_study(
    methods: Sequence[Method],
    datasets: Sequence[str],
    *,
    out: Path,
    design: StudySettings = StudySettings(),
    scoring: Scoring = Scoring(),
    execution: Execution = Execution(),
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Score and tune every method on every dataset; write the study's outputs.

    ``design``: the budget, strategy, sweeps, seed, sherlock's candidate pool (see
    ``tune_method``), groups and tune window; ``scoring``: the protocol and size
    limit. The sequences this process kept are dropped at the end (their files may
    change before the next study)."""
    from spot_framework.datasets.cache import forget_sequences

    try:
        return _run_study(methods, datasets, out, design, scoring, execution, progress)
    finally:
        forget_sequences()


def _run_study(
    methods: Sequence[Method],
    datasets: Sequence[str],
    out: Path,
    design: StudySettings,
    scoring: Scoring,
    execution: Execution,
    progress: Callable[[int, int], None] | None,
) -> dict[str, Any]:
    budget, strategy, seed, pool = design.budget, design.strategy, design.seed, design.pool
    sweeps = design.sweeps
    protocol, max_size = scoring.protocol, scoring.max_size
    check_study_options(
        methods, datasets, budget=budget, strategy=strategy, sweeps=sweeps, groups=design.groups
    )
    names = [m.name for m in methods]
    # with a tune window, tunes and choices see each video's first frames only; the
    # figures reported are full runs of what was chosen (``full_of``)
    full_of: dict[str, str] = {}
    plan = []
    for spec, key, value in sweep_specs(datasets, sweeps):
        tuned = spec
        if design.tune_window:
            tuned = with_option(tuned, "window", str(design.tune_window))
        if design.tune_lead is not None:
            tuned = with_option(tuned, "lead", str(design.tune_lead))
        full_of[tuned] = spec
        plan.append((tuned, key, value, list(open_dataset(tuned).sequences())))
    for spec, _, _, sequences in plan:
        unlabelled = [s.name for s in sequences if not has_ground_truth(s)]
        if unlabelled:
            raise UsageError(
                f"{spec}: sequence {unlabelled[0]!r} has no ground truth; a study scores "
                "every sample against it. Give a dataset with ground truth"
            )
    with locked(out, "study"):  # every option checked: a second study on out is refused
        sweep_temporaries(out)  # what a killed command left half-written
        budgets = {m.name: min(budget, space_size(m) if m.spec.space else 0) for m in methods}
        # per sequence: the samples, the candidates scored on it, its three full runs
        total = sum(  # a tune's sample 0 (the defaults) and its budget, per sequence
            len(seqs) * (budgets[m.name] + 1 + len(seqs) + 4) for m in methods for *_, seqs in plan
        )
        done = [0]

        def tick(count: int) -> None:
            done[0] += count
            if progress is not None:
                progress(done[0], total)

        rows: list[dict[str, Any]] = []
        group_lines: list[dict[str, Any]] = []
        tune_seconds: dict[tuple[str, str], float] = {}
        from spot_framework.files import slug

        for method in methods:
            summaries: dict[str, Mapping[str, Any]] = {}
            samples = budgets[method.name]
            # a space no larger than the budget is explored whole
            chosen_strategy = "grid" if samples and space_size(method) <= budget else strategy
            for spec, sweep_key, sweep_value, sequences in plan:
                folder = out / "tunes" / slug(method.name) / slug(spec)
                folder.mkdir(parents=True, exist_ok=True)
                summary: dict[str, Any] = {"sequences": {}}
                if samples:
                    counted = [0]

                    def tune_progress(
                        count: int,
                        _total: int,
                        _note: str | None = None,
                        counted: list[int] = counted,
                    ) -> None:
                        tick(count - counted[0])
                        counted[0] = count

                    summary = tune_method(
                        method,
                        [spec],
                        out=folder,
                        progress=tune_progress,
                        explorer=ExplorerSettings(
                            strategy=chosen_strategy, budget=str(samples), seed=seed, pool=pool
                        ),
                        scoring=scoring,
                        execution=execution,
                    )
                    tick(len(sequences) * samples - counted[0])  # resumed samples count as done
                summaries[spec] = summary
                spent = _tune_seconds(folder) if samples else 0.0
                tune_seconds[(method.name, full_of[spec])] = spent
                rows += _score_candidates(
                    method,
                    spec,
                    sequences,
                    summary,
                    folder,
                    runs=StudyRuns(execution, (protocol, max_size), tick),
                    extra={"sweep_key": sweep_key, "sweep_value": sweep_value, "samples": samples},
                    full_spec=full_of[spec],
                )
            if design.groups:
                group_lines += held_out_across_groups(
                    method,
                    {spec: sequences for spec, _, _, sequences in plan},
                    summaries,
                    {tuned: group for group, spec in design.groups for tuned in full_of
                     if full_of[tuned] == spec},
                    rows,
                    folder=out / "tunes" / slug(method.name),
                    runs=StudyRuns(execution, (protocol, max_size)),
                    full_of=full_of,
                )  # fmt: skip
        for row in rows:  # reported under the dataset given, with what the tunes saw
            row["tuned_on"] = row["dataset"]
            row["dataset"] = full_of[row["dataset"]]
        study = {
            "meta": {
                "methods": names,
                "datasets": list(datasets),
                "sweeps": list(sweeps),
                "budget": budget,
                "strategy": strategy,
                "pool": pool,
                "seed": seed,
                "protocol": protocol,
                "max_size": max_size,
                "scoring_version": SCORING_VERSION,
                "budgets": budgets,
                "groups": [list(pair) for pair in design.groups],
                "tune_window": design.tune_window,
                "tune_lead": design.tune_lead,
            },
            "rows": rows,
            "datasets": [
                {**line, "tune_seconds": tune_seconds.get((line["method"], line["dataset"]))}
                for line in dataset_lines(rows)
            ],
            "comparisons": comparisons(rows),
        }
        if design.groups:
            study["groups"] = group_lines
            study["group_comparisons"] = comparisons(
                [
                    {
                        "method": r["method"],
                        "dataset": r["group"],
                        "sequence": f"{r['dataset']}/{r['sequence']}",
                        "heldout_f1": r["group_heldout_f1"],
                    }
                    for r in rows
                ]
            )
        from spot_framework.tuning.study_report import write_study

        write_study(out, study)
        return study


@dataclass(frozen=True)
class StudyRuns:
    """How a study's runs are made: where (``execution``), how they are scored (the
    protocol and the size limit) and the progress they report (``tick(count)``)."""

    execution: Execution
    scoring: tuple[str, float | None]
    tick: Callable[[int], None] = field(default=lambda _count: None)


def _score_candidates(
    method: Method,
    spec: str,
    sequences: Sequence[Any],
    summary: Mapping[str, Any],
    folder: Path,
    *,
    runs: StudyRuns,
    extra: Mapping[str, Any],
    full_spec: str | None = None,
) -> list[dict[str, Any]]:
    """The defaults and every sequence's best configuration, scored on every sequence;
    one row per sequence with its defaults, tuned and held-out scores. ``full_spec``:
    the whole videos ``spec`` is a window of (their full runs give the figures)."""
    names = [s.name for s in sequences]
    keys = list(method.spec.space)
    candidates: dict[str, list[str]] = {}  # candidate (JSON of its config) -> its sources
    configs: dict[str, dict[str, Any]] = {}
    defaults = default_configuration(method)
    for source, config in [("defaults", defaults)] + [
        (name, summary["sequences"][name]["best_f1_configuration"])
        for name in names
        if name in summary["sequences"]
    ]:
        key = json.dumps(config, sort_keys=True)
        candidates.setdefault(key, []).append(source)  # defaults first
        configs.setdefault(key, dict(config))
    log = SampleLog(folder / "study-samples.csv", sample_columns(keys))
    evaluator = Evaluator(
        method, log, scoring=runs.scoring, execution=runs.execution, progress=None, total=0
    )
    try:
        for sequence in sequences:
            evaluator.measure(spec, sequence, list(configs.values()))
            runs.tick(len(configs))
    finally:
        evaluator.close()
    f1 = {c: {n: float(log.rows[config_key(n, configs[c])]["f1"]) for n in names} for c in configs}
    default_key = json.dumps(defaults, sort_keys=True)
    rows = []
    for name in names:
        tuned = summary["sequences"].get(name)
        best_f1, best_config = None, None
        if tuned is not None:  # the best configuration found, the defaults included
            best_f1, best_config = tuned["best_f1"], tuned["best_f1_configuration"]
            if f1[default_key][name] > best_f1:
                best_f1, best_config = f1[default_key][name], defaults
        chosen = choose_heldout(f1, candidates, names, name)
        rows.append(
            {
                "method": method.name,
                "dataset": spec,
                **extra,
                "sequence": name,
                "default_f1": f1[default_key][name],
                "best_f1": best_f1,
                "ap": None if tuned is None else tuned["ap"],
                "heldout_f1": None if chosen is None else f1[chosen][name],
                "heldout_from": None
                if chosen is None
                else next(s for s in candidates[chosen] if s != name),
                "best_configuration": best_config,
                "heldout_configuration": None if chosen is None else configs[chosen],
            }
        )
    _add_track_scores(method, full_spec or spec, rows, defaults, folder, runs)
    if full_spec is not None and full_spec != spec:
        for row in rows:  # the choice saw the window; the figures are the whole videos'
            for role in ROLES:
                row[f"{role}_f1_window"] = row[f"{role}_f1"]
                row[f"{role}_f1"] = row.pop(f"{role}_f1_full")
    else:
        for row in rows:
            for role in ROLES:
                row.pop(f"{role}_f1_full", None)
    return rows


def _tune_seconds(folder: Path) -> float:
    """The seconds a tune's samples took, summed from its ``samples.csv``."""
    import csv

    path = folder / "samples.csv"
    if not path.is_file():
        return 0.0
    with open(path, newline="", encoding="utf-8") as handle:
        return float(sum(float(row.get("seconds") or 0) for row in csv.DictReader(handle)))


def held_out_across_groups(
    method: Method,
    sequences: Mapping[str, Sequence[Any]],
    summaries: Mapping[str, Mapping[str, Any]],
    group_of: Mapping[str, str],
    rows: list[dict[str, Any]],
    *,
    folder: Path,
    runs: StudyRuns,
    full_of: Mapping[str, str] | None = None,
) -> list[dict[str, Any]]:
    """Each group scored with the configuration chosen on the *other* groups.

    The candidates are the defaults and every sequence's best-F1 configuration (its
    tune's); for a group, those found outside it, and the one with the best mean F1
    over the other groups' sequences is chosen. Nothing of the group's ground truth
    enters the choice. Every candidate is scored on every sequence (kept with each
    dataset's ``study-samples.csv``, so a resumed study recomputes nothing). Adds
    ``group`` and ``group_heldout_f1`` to ``method``'s ``rows``; one line per group.
    ``folder``: the method's tunes (a folder per dataset). ``full_of``: the whole
    videos each spec is a window of (the choice sees the window; the group's figures
    are full runs of what was chosen).
    """
    from spot_framework.files import slug

    defaults = default_configuration(method)
    candidates: dict[str, list[str]] = {}  # candidate (JSON) -> the groups that found it
    configs: dict[str, dict[str, Any]] = {}
    for source, config in [("defaults", defaults)] + [
        (group_of[spec], found["best_f1_configuration"])
        for spec, summary in summaries.items()
        for found in summary["sequences"].values()
    ]:
        key = json.dumps(config, sort_keys=True)
        candidates.setdefault(key, []).append(source)
        configs.setdefault(key, dict(config))
    keys = list(method.spec.space)
    f1: dict[str, dict[tuple[str, str], float]] = {c: {} for c in configs}
    for spec, members in sequences.items():
        log = SampleLog(folder / slug(spec) / "study-samples.csv", sample_columns(keys))
        evaluator = Evaluator(
            method, log, scoring=runs.scoring, execution=runs.execution, progress=None, total=0
        )
        try:
            for sequence in members:
                evaluator.measure(spec, sequence, list(configs.values()))
        finally:
            evaluator.close()
        for c, config in configs.items():
            for sequence in members:
                f1[c][(spec, sequence.name)] = float(
                    log.rows[config_key(sequence.name, config)]["f1"]
                )
    lines = []
    for group in dict.fromkeys(group_of.values()):
        inside = [
            (s, q.name) for s, members in sequences.items() if group_of[s] == group for q in members
        ]
        outside = [
            (s, q.name) for s, members in sequences.items() if group_of[s] != group for q in members
        ]
        best, best_mean = None, -np.inf
        for c, sources in candidates.items():
            if all(source == group for source in sources):
                continue  # found by the group's own tunes only
            mean = float(np.mean([f1[c][key] for key in outside]))
            if mean > best_mean:
                best, best_mean = c, mean
        assert best is not None  # the defaults are always a candidate
        score: dict[tuple[str, str], float | None] = {key: f1[best][key] for key in inside}
        for spec in {s for s, _ in inside}:
            whole = (full_of or {}).get(spec, spec)
            if whole != spec:  # a window chose: the figures are full runs
                wanted = {
                    config_key(name, configs[best]): (name, configs[best])
                    for s, name in inside
                    if s == spec
                }
                kept = full_runs(method, whole, wanted, folder / slug(spec), runs)
                for s, name in inside:
                    if s == spec:
                        score[(s, name)] = kept[config_key(name, configs[best])].get("f1")
        scores = [score[key] for key in inside]
        for row in rows:
            if row["method"] == method.name and (row["dataset"], row["sequence"]) in inside:
                row["group"] = group
                row["group_heldout_f1"] = score[(row["dataset"], row["sequence"])]
        chosen_on = sorted({group_of[s] for s in sequences if group_of[s] != group})
        lines.append(
            {
                "method": method.name,
                "group": group,
                "chosen_on": chosen_on,
                "sequences": len(inside),
                "heldout_f1": mean_of(scores),
                "heldout_f1_interval": interval_of(scores),
                "chosen_on_f1": best_mean,
                "configuration": configs[best],
                "found_by": next(s for s in candidates[best] if s != group),
            }
        )
    return lines


def _track_job(
    method_toml: str,
    config: dict[str, Any],
    dataset: str,
    sequence_name: str,
    scoring: tuple[str, float | None],
) -> dict[str, float | None]:
    """One configuration run in full on one sequence (in this process or a worker):
    its F1 and tracking scores."""
    import tomllib

    from spot_framework.bench import run_cell
    from spot_framework.datasets.cache import sequence_for
    from spot_framework.methods import parse_method, resolve

    method = resolve(parse_method(tomllib.loads(method_toml))).with_overrides(config)
    sequence = sequence_for(dataset, sequence_name, reuse=True)
    protocol, max_size = scoring
    cell = run_cell(
        method,
        sequence,
        dataset=dataset,
        scoring=Scoring(protocol, max_size),
        score_failed=True,  # scored as the tune scored it
    )
    return {**{name: cell.scores.get(name) for name in ("f1", *track_scores())}, "fps": cell.fps}


def _add_track_scores(
    method: Method,
    spec: str,
    rows: list[dict[str, Any]],
    defaults: dict[str, Any],
    folder: Path,
    runs: StudyRuns,
) -> None:
    """Each row's defaults, tuned and held-out configurations run in full for HOTA,
    MOTA and IDF1 (``{role}_{score}`` in the row). Kept in ``study-tracks.json``, so a
    resumed study runs none again. A run whose worker died has no tracking scores
    (and is tried again by a resumed study)."""
    wanted: dict[str, tuple[str, dict[str, Any]]] = {}
    for row in rows:
        for config in (defaults, row["best_configuration"], row["heldout_configuration"]):
            if config is not None:
                wanted.setdefault(config_key(row["sequence"], config), (row["sequence"], config))
    kept = full_runs(method, spec, wanted, folder, runs, 3 * len(rows))
    for row in rows:
        roles = {
            "default": defaults,
            "best": row["best_configuration"],
            "heldout": row["heldout_configuration"],
        }
        for role in ROLES:
            config = roles[role]
            found = None if config is None else kept[config_key(row["sequence"], config)]
            for score in track_scores():
                row[f"{role}_{score}"] = None if found is None else found[score]
            row[f"{role}_f1_full"] = None if found is None else found.get("f1")
        # the defaults' own time per frame, from their full run (reading frames aside)
        fps = kept[config_key(row["sequence"], defaults)].get("fps")
        row["default_ms_per_frame"] = 1000.0 / fps if fps else None


def full_runs(
    method: Method,
    spec: str,
    wanted: Mapping[str, tuple[str, dict[str, Any]]],
    folder: Path,
    runs: StudyRuns,
    ticks: int = 0,
) -> dict[str, dict[str, float | None]]:
    """The full runs of ``wanted`` (key -> sequence name, configuration) on ``spec``'s
    sequences: F1, the tracking scores and fps, by key. Kept in ``study-tracks.json``
    (a resumed study runs none again); a run whose worker died has no scores (and is
    tried again by a resumed study). ``ticks``: the progress the runs stand for."""
    import warnings

    path = folder / "study-tracks.json"
    kept: dict[str, dict[str, float | None]] = {}
    if path.is_file():
        kept = json.loads(path.read_text(encoding="utf-8"))
    todo = {k: v for k, v in wanted.items() if k not in kept}
    runs.tick(max(ticks - len(todo), 0))
    died: dict[str, dict[str, float | None]] = {}
    if todo:
        toml = method.resolved_spec().to_toml()
        work = [
            Job(key, _track_job, (toml, config, spec, name, runs.scoring), group=name)
            for key, (name, config) in todo.items()
        ]
        with JobExecutor(runs.execution) as jobs:
            for done in jobs.run(work):
                name, config = todo[done.job.key]
                if done.died is not None:
                    warnings.warn(
                        f"{name}: the full run of {config} for its tracking scores failed "
                        f"({done.died}); its HOTA, MOTA and IDF1 are left empty",
                        stacklevel=2,
                    )
                    died[done.job.key] = dict.fromkeys(track_scores())
                else:
                    kept[done.job.key] = done.value
                    atomic_write(path, strict_json.dumps(kept, indent=1))  # each as it comes
                runs.tick(1)
    return {**kept, **died}
