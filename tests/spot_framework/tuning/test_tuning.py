"""Tuning: shared-work grid equals one-by-one runs, ADRS, determinism, resumability."""

from __future__ import annotations

import json
import types
import warnings
from pathlib import Path
from typing import Any, get_args
from unittest import mock

import numpy as np
import pandas as pd
import pytest

from spot_framework.bench import run_cell
from spot_framework.datasets import open_dataset
from spot_framework.errors import UsageError
from spot_framework.methods import load_method, space_grid
from spot_framework.registry import build_catalogue, use_catalogue
from spot_framework.tuning import evaluator as evaluator_module
from spot_framework.tuning import explorers as explorers_module
from spot_framework.tuning import log as log_module
from spot_framework.tuning import plots as plots_module
from spot_framework.tuning import references as references_module
from spot_framework.tuning import table as table_module
from spot_framework.tuning import tune as tune_module
from spot_framework.tuning.explorers import (
    SMOOTH_AGREEMENT,
    Surrogate,
    _Model,
    initial_size,
    random_search,
    rbf_loo_agreement,
    sherlock,
)
from spot_framework.tuning.grid import build_tree, count_nodes, evaluate_shared
from spot_framework.tuning.pareto import (
    adrs,
    expected_hypervolume_gains_2d,
    hypervolume_2d,
    hypervolume_gains,
    hypervolume_gains_2d,
    pareto_mask,
    reference_distances,
)
from spot_stages.particle_filter import ParticleFilter

TABLE = Path(__file__).parents[3] / "benchmarks" / "data" / "slambench_orbslam2.csv"
SQUARES = "synthetic-squares:frames=15,size=64,squares=2,contrast=30"
PARTIAL_GRID = "ignore:--strategy grid with a budget"
# the tests cut grids short to stay small; the warning that says so is tested below
pytestmark = pytest.mark.filterwarnings(PARTIAL_GRID)


def test_grid_scores_equal_one_by_one_runs():
    method = load_method("fd")
    configs = space_grid(method)[::7]
    (sequence,) = open_dataset(SQUARES).sequences()
    shared = evaluate_shared(method, configs, sequence)
    for config, counts in zip(configs, shared, strict=True):
        alone = run_cell(method.with_overrides(config), sequence, dataset="t")
        assert (counts.tp, counts.fp, counts.fn) == (alone.tp, alone.fp, alone.fn), config


def test_a_tune_stopped_on_its_second_sequence_leaves_the_first_ones_summary(tmp_path, monkeypatch):
    real = tune_module.open_dataset

    def stopping(spec):
        if spec == SQUARES_B:
            raise KeyboardInterrupt  # Ctrl-C while the second sequence starts
        return real(spec)

    arguments = {"strategy": "random", "budget": "2", "out": tmp_path}
    tune_module.tune_method(load_method("fd"), [SQUARES_B], **arguments)  # an earlier run
    monkeypatch.setattr(tune_module, "open_dataset", stopping)
    with pytest.raises(KeyboardInterrupt):
        tune_module.tune_method(load_method("fd"), [SQUARES, SQUARES_B], **arguments)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["complete"] is False
    assert list(summary["sequences"]) == ["squares-0"]  # not the earlier run's squares-5
    monkeypatch.undo()
    done = tune_module.tune_method(load_method("fd"), [SQUARES, SQUARES_B], **arguments)
    assert done["complete"] is True and len(done["sequences"]) == 2


def test_tune_scores_with_the_size_limit_it_is_given(tmp_path):
    method = load_method("fd")
    (sequence,) = open_dataset(SQUARES).sequences()
    summaries = {}
    for limit in (None, 3.0):
        out = tmp_path / str(limit)
        summaries[limit] = tune_module.tune_method(
            method, [SQUARES], strategy="random", budget="4", out=out, max_size=limit
        )
        rows = pd.read_csv(out / "samples.csv")
        for _, row in rows.iterrows():
            config = {k: int(row[k]) for k in method.spec.space}
            alone = run_cell(method.with_overrides(config), sequence, dataset="t", max_size=limit)
            assert (row["tp"], row["fp"], row["fn"]) == (alone.tp, alone.fp, alone.fn)
    # squares of 6 px: a 3 px limit turns their detections into false positives
    assert summaries[3.0]["sequences"] != summaries[None]["sequences"]
    assert summaries[3.0]["max_size"] == 3.0
    with pytest.raises(UsageError, match="--max-size None there, 3.0 here"):
        tune_module.tune_method(
            method, [SQUARES], strategy="random", budget="4", out=tmp_path / "None", max_size=3.0
        )


# a background stage that fails on one frame when its threshold is above 20: by
# raising (in process), or by killing its own process (a segfault, the OOM killer)
FAILING_STAGE = """
import os, signal
from typing import ClassVar
from pydantic import Field
from spot_framework import hookimpl
from spot_framework.stages import StageConfig
from spot_framework.types import Foreground


class Fails:
    name: ClassVar[str] = "NAME"
    kind: ClassVar[str] = "background"

    class Config(StageConfig):
        threshold: float = Field(15.0, description="fails above 20")

    def __init__(self, config):
        self.threshold = config.threshold
        self.count = 0

    def reset(self):
        self.count = 0

    def apply(self, image, motion):
        self.count += 1
        if self.count == FRAME and self.threshold > 20:
            FAILURE
        return Foreground.from_mask(image > self.threshold + 100)


@hookimpl
def spot_register_stages(registry):
    registry.add(Fails)
"""
RAISING = FAILING_STAGE.replace("NAME", "test.raises_above").replace("FRAME", "6")
RAISING = RAISING.replace("FAILURE", 'raise RuntimeError("boom on frame 6")')
KILLING = FAILING_STAGE.replace("NAME", "killtest.kills").replace("FRAME", "3")
KILLING = KILLING.replace("FAILURE", "os.kill(os.getpid(), signal.SIGKILL)")


def _failing_method(folder: Path, name: str, stage: str) -> Path:
    """A method file: ``stage`` as background, over thresholds 10 and 30, kernels 1 and 3."""
    toml = folder / f"{name}.toml"
    toml.write_text(
        f'name = "{name}"\n[preprocessor]\nuse = "generic.gray"\n'
        f'[background]\nuse = "{stage}"\n[denoiser]\nuse = "generic.morphology"\n'
        '[regions]\nuse = "generic.components"\n[associator]\nuse = "generic.iou"\n'
        '[space]\n"background.threshold" = [10, 30]\n"denoiser.kernel" = [1, 3]\n'
    )
    return toml


def _raising_catalogue():
    return _catalogue_of(RAISING, "raises")


def _catalogue_of(source: str, name: str):
    """The installed plugins and one more, ``source`` run as a plugin module in process."""
    namespace: dict[str, Any] = {}
    exec(compile(source, f"{name}_plugin", "exec"), namespace)
    plugin = types.SimpleNamespace(spot_register_stages=namespace["spot_register_stages"])
    return use_catalogue(build_catalogue([(name, plugin)]))


def test_a_raising_configuration_fails_alone_and_scores_as_its_failed_run():
    with _raising_catalogue():
        method = load_method("fd:background.use=test.raises_above")
        configs = [
            {"background.threshold": t, "denoiser.kernel": k} for t in (10, 30) for k in (1, 3)
        ]
        (sequence,) = open_dataset(SQUARES).sequences()
        failures: dict[int, str] = {}
        shared = evaluate_shared(method, configs, sequence, failures=failures)
        assert sorted(failures) == [2, 3] and "boom on frame 6" in failures[2]
        for config, counts in zip(configs, shared, strict=True):
            alone = run_cell(
                method.with_overrides(config), sequence, dataset="t", score_failed=True
            )
            assert alone.status == ("failed" if config["background.threshold"] > 20 else "ok")
            assert (counts.tp, counts.fp, counts.fn) == (alone.tp, alone.fp, alone.fn), config
        assert shared[0].tp > 0


RAISING_TRACKER = """
from typing import ClassVar

import numpy as np
from pydantic import Field

from spot_framework.hookspecs import hookimpl
from spot_framework.stages import StageConfig
from spot_framework.types import Tracks


class RaisesWhenItSeesBoxes:
    name: ClassVar[str] = "test.raises_on_boxes"
    kind: ClassVar[str] = "associator"

    class Config(StageConfig):
        frame: int = Field(6, ge=1, description="the frame on which boxes make it raise")

    def __init__(self, config):
        self.at = config.frame
        self.count = 0

    def reset(self):
        self.count = 0

    def associate(self, detections, motion):
        self.count += 1
        if self.count == self.at and len(detections):
            raise RuntimeError(f"boxes on frame {self.at}")
        return Tracks(detections.xyxy, np.arange(len(detections)))


@hookimpl
def spot_register_stages(registry):
    registry.add(RaisesWhenItSeesBoxes)
"""


def test_a_raising_associator_fails_the_configurations_that_gave_it_that_input_only():
    # the grid calls one associator per group of configurations whose inputs were the
    # same so far; a failure is still each configuration's own, as in its plain run
    with _catalogue_of(RAISING_TRACKER, "tracker"):
        method = load_method("fd:associator.use=test.raises_on_boxes")
        configs = [
            {"background.threshold": t, "denoiser.kernel": k} for t in (10, 250) for k in (1, 3)
        ]
        (sequence,) = open_dataset(SQUARES).sequences()
        failures: dict[int, str] = {}
        shared = evaluate_shared(method, configs, sequence, failures=failures)
        assert sorted(failures) == [0, 1] and "boxes on frame 6" in failures[0]
        for config, counts in zip(configs, shared, strict=True):
            alone = run_cell(
                method.with_overrides(config), sequence, dataset="t", score_failed=True
            )
            assert alone.status == ("failed" if config["background.threshold"] < 100 else "ok")
            assert (counts.tp, counts.fp, counts.fn) == (alone.tp, alone.fp, alone.fn), config


def test_a_tune_goes_on_past_raising_configurations_and_names_them(tmp_path):
    with _raising_catalogue():
        toml = _failing_method(tmp_path, "raises", "test.raises_above")
        method = load_method(str(toml))
        with pytest.warns(UserWarning, match="failed .*boom on frame 6") as caught:
            tune_module.tune_method(method, [SQUARES], strategy="grid", budget="100%", out=tmp_path)
    samples = pd.read_csv(tmp_path / "samples.csv")
    assert len(samples) == len(space_grid(method))
    raised = samples["background.threshold"] > 20
    assert len([w for w in caught if "boom on frame 6" in str(w.message)]) == raised.sum()
    # scored as the failed runs they are: recall only from the frames before the failure
    assert samples.loc[raised, "recall"].max() < samples.loc[~raised, "recall"].max()


def _pool_grid_command(toml: Path, out: Path) -> list[str]:
    """``spot-bench tune``: the whole grid of ``toml`` on SQUARES, on a 2-worker pool."""
    import sys

    command = [sys.executable, "-m", "spot_framework.cli", "tune", "--method", str(toml)]
    command += ["--datasets", SQUARES, "--strategy", "grid", "--budget", "100%", "--jobs", "2"]
    return command + ["--out", str(out)]


@pytest.mark.slow
def test_a_tune_on_a_pool_goes_on_past_a_configuration_that_kills_its_worker(
    tmp_path, plugin_environment, run_group
):
    toml = _failing_method(tmp_path, "kills", "killtest.kills")
    env = plugin_environment(tmp_path / "site", "killtest", KILLING)
    command = _pool_grid_command(toml, tmp_path / "out")
    result = run_group(command, env=env, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stderr.count("killed its worker process") == 2
    samples = pd.read_csv(tmp_path / "out" / "samples.csv")
    assert len(samples) == 4
    (sequence,) = open_dataset(SQUARES).sequences()
    truth = sequence.ground_truth
    boxes = sum(len(truth.for_frame(i)) for i in range(truth.num_frames))
    died = samples[samples["background.threshold"] > 20]
    assert (died[["tp", "fp", "fn"]].to_numpy() == [0, 0, boxes]).all()
    assert (samples[samples["background.threshold"] < 20]["recall"] > 0).all()
    # a restart computes nothing again, the dead configurations included
    again = run_group(command, env=env, timeout=300)
    assert again.returncode == 0 and "killed its worker" not in again.stderr
    assert len(pd.read_csv(tmp_path / "out" / "samples.csv")) == 4


@pytest.mark.slow
def test_a_tune_on_a_pool_shows_its_workers_warnings_once(
    tmp_path, plugin_environment, run_group, warning_plugin
):
    toml = _failing_method(tmp_path, "warns", "warntest.warns")
    env = plugin_environment(tmp_path / "site", "warntest", warning_plugin)
    command = _pool_grid_command(toml, tmp_path / "out")
    result = run_group(command, env=env, timeout=300)
    assert result.returncode == 0, result.stderr
    assert len(pd.read_csv(tmp_path / "out" / "samples.csv")) == 4
    # two batches, one per worker: each worker used to show it on its own stderr
    assert result.stderr.count("this stage warns on every frame") == 1, result.stderr


@pytest.mark.slow
def test_a_tune_on_dask_goes_on_past_a_configuration_that_kills_its_workers(
    tmp_path, monkeypatch, plugin_environment
):
    distributed = pytest.importorskip("distributed")
    import dask

    site = tmp_path / "site"
    plugin_environment(site, "killtest", KILLING)
    monkeypatch.syspath_prepend(str(site))  # the workers' processes inherit the path
    toml = _failing_method(tmp_path, "kills", "killtest.kills")
    with (
        use_catalogue(build_catalogue()),
        dask.config.set(
            {"distributed.scheduler.allowed-failures": 0}  # a task whose worker dies fails
        ),
    ):
        method = load_method(str(toml))
        with distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster:
            with pytest.warns(UserWarning, match="killed its worker") as caught:
                tune_module.tune_method(
                    method,
                    [SQUARES],
                    strategy="grid",
                    budget="100%",
                    out=tmp_path / "out",
                    executor=f"dask://{cluster.scheduler_address}",
                    jobs=2,
                )
    assert len([w for w in caught if "killed its worker" in str(w.message)]) == 2
    samples = pd.read_csv(tmp_path / "out" / "samples.csv")
    assert len(samples) == 4
    died = samples[samples["background.threshold"] > 20]
    assert (died["tp"] == 0).all() and (died["fn"] > 0).all()
    assert (samples[samples["background.threshold"] < 20]["recall"] > 0).all()


def test_a_batch_submitted_to_a_pool_already_broken_runs_on_a_fresh_one(
    tmp_path, monkeypatch, broken_on_submit
):
    from spot_framework import jobs

    pools = [broken_on_submit(2), jobs.InlineExecutor()]
    made: list[Any] = []

    def make_pool(name, count, channel=None):
        made.append(pools[len(made)])
        return made[-1], lambda: None

    monkeypatch.setattr(jobs, "make_pool", make_pool)
    method = load_method("fd")
    pool = {"executor": "process", "jobs": 2}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing is reported dead: nothing died
        warnings.filterwarnings("ignore", message="--strategy grid with a budget")
        tune_module.tune_method(
            method, [SQUARES], strategy="grid", budget="8", out=tmp_path / "pool", seed=3, **pool
        )
    assert len(made) == 2  # two batches of 4: the second found the pool broken
    monkeypatch.undo()
    local = {"executor": "local", "jobs": 2}
    tune_module.tune_method(
        method, [SQUARES], strategy="grid", budget="8", out=tmp_path / "local", seed=3, **local
    )
    assert _samples(tmp_path / "pool" / "samples.csv") == _samples(
        tmp_path / "local" / "samples.csv"
    )
    assert len(_samples(tmp_path / "pool" / "samples.csv")) == 8


def test_the_tree_shares_upstream_stages():
    method = load_method("spot")
    configs = space_grid(method)
    # Table 3.1: kp 5 x h 6 x s 3 upstream groups, eps x m x ko downstream
    assert len(configs) == 5 * 6 * 3 * 5 * 8 * 4
    # Table 3.1's eps = 0.5 px empties every mask, and each such configuration says so
    with pytest.warns(UserWarning, match="eps=0.5 < 1 px"):
        nodes = count_nodes(build_tree([method.with_overrides(c) for c in configs[:320]]))
    assert nodes["preprocessor"] == 1 and nodes["background"] == 2
    # spot.dbscan's steps: neighbours counted per eps, survivors per (eps, m), closed
    # per (eps, m, ko), under each of the two background groups
    assert nodes["denoiser.neighbours"] == 2 * 5
    assert nodes["denoiser.survivors"] == 2 * 5 * 8
    assert nodes["denoiser.closing"] == 320
    assert nodes["regions"] == nodes["associator"] == 320


def test_grid_with_stage_steps_scores_equal_one_by_one_runs():
    # Spot's denoiser shares its steps across configurations; every count stays that of
    # the configuration's own plain run
    method = load_method("spot", {"registration.history": 7})
    every = space_grid(method)
    upstream = {"preprocessor.kp": 3, "background.h": 3, "background.s": 5}
    group = [c for c in every if all(c[k] == v for k, v in upstream.items())]
    picked = [c for c in group if c["denoiser.eps"] >= 1.5][::7]  # 19 of 128
    assert len({(c["denoiser.eps"], c["denoiser.m"]) for c in picked}) > 10
    (sequence,) = open_dataset("synthetic-viso:frames=16,size=160,seed=1").sequences()
    calls = []
    real = ParticleFilter.associate

    def counted(self, detections, motion):
        calls.append(1)
        return real(self, detections, motion)

    with mock.patch.object(ParticleFilter, "associate", counted):
        shared = evaluate_shared(method, picked, sequence)
    assert sum(c.tp > 0 for c in shared) >= 5
    # configurations whose regions were the same on every frame so far share one
    # filter: fewer calls than configurations x frames, the counts unchanged
    assert len(calls) < len(picked) * sequence.num_frames
    for config, counts in zip(picked, shared, strict=True):
        alone = run_cell(method.with_overrides(config), sequence, dataset="t")
        assert (counts.tp, counts.fp, counts.fn) == (alone.tp, alone.fp, alone.fn), config


def test_adrs_is_zero_on_the_reference_and_grows_as_points_go():
    table = pd.read_csv(TABLE)
    values = table[["time", "error"]].to_numpy()
    front = values[pareto_mask(values, ["min", "min"])]
    assert len(front) == 14
    assert adrs(front, front, ["min", "min"]) == 0.0
    previous = 0.0
    for drop in range(1, 10):
        current = adrs(front, front[drop:], ["min", "min"])
        assert current >= previous
        previous = current
    assert previous > 0
    # the maximising form: precision/recall style
    assert adrs(np.array([[0.8, 0.5]]), np.array([[0.4, 0.5]]), ["max", "max"]) == 0.5


def test_adrs_counts_each_reference_point_once():
    # an exhaustive front may hold several configurations that score the same; the
    # reference set is a set, or a missed tied point would count twice
    reference = np.array([[0.8, 0.5], [0.8, 0.5], [0.8, 0.5], [0.5, 0.9]])
    found = np.array([[0.5, 0.9]])
    assert adrs(reference, found, ["max", "max"]) == pytest.approx((0.375 + 0.0) / 2)
    # which point is missed, and by how much (distinct points, in np.unique's order)
    missed = reference_distances(reference, found, ["max", "max"])
    assert missed.tolist() == pytest.approx([0.0, 0.375])


def test_hypervolume_2d():
    points = np.array([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]])
    assert hypervolume_2d(points, ["min", "min"], np.array([4.0, 4.0])) == pytest.approx(6.0)
    assert hypervolume_2d(points, ["max", "max"], np.zeros(2)) == pytest.approx(6.0)


def _slambench() -> tuple[np.ndarray, np.ndarray]:
    """The SLAMBench table's features (log knobs) and objectives (time, error)."""
    table = pd.read_csv(TABLE)
    knobs = [c for c in table.columns if c.startswith("knob_")]
    return np.log(table[knobs].to_numpy(float)), table[["time", "error"]].to_numpy()


def _beats_chance(run, features: np.ndarray, values: np.ndarray) -> bool:
    """Whether ``run``'s front is nearer the exact one (ADRS) than the median of five
    random searches of as many samples."""
    directions = ["min", "min"]
    reference = values[pareto_mask(values, directions)]
    found = run.array()
    ours = adrs(reference, found[pareto_mask(found, directions)], directions)
    chance = []
    for seed in range(5):
        r = random_search(features, lambda i: values[i], len(run.indices), seed=seed).array()
        chance.append(adrs(reference, r[pareto_mask(r, directions)], directions))
    return bool(ours < np.median(chance))


@pytest.mark.slow
def test_sherlock_is_deterministic_and_beats_chance_on_a_real_table():
    features, values = _slambench()
    a = sherlock(features, lambda i: values[i], ["min", "min"], 40, seed=3)  # the defaults
    b = sherlock(features, lambda i: values[i], ["min", "min"], 40, seed=3)
    assert a.indices == b.indices and len(set(a.indices)) == 40
    assert _beats_chance(a, features, values)


@pytest.mark.slow
def test_sherlock_batches_are_distinct_proposals_scored_together():
    table = pd.read_csv(TABLE)
    knobs = [c for c in table.columns if c.startswith("knob_")]
    features = np.log(table[knobs].to_numpy(float))
    values = table[["time", "error"]].to_numpy()
    told: list[list[int]] = []
    run = sherlock(
        features, lambda i: values[i], ["min", "min"], 30, seed=2, batch=3, prefetch=told.append
    )
    assert len(run.indices) == len(set(run.indices)) == 30
    initial = run.actions.count("initial")
    assert told[0] == run.indices[:initial]  # the initial design, then batches of 3
    assert [len(b) for b in told[1:]] == [3] * ((30 - initial) // 3) + (
        [(30 - initial) % 3] if (30 - initial) % 3 > 1 else []
    )
    assert [i for b in told[1:] for i in b] == run.indices[initial : initial + 3 * len(told[1:])]
    again = sherlock(features, lambda i: values[i], ["min", "min"], 30, seed=2, batch=3)
    assert again.indices == run.indices  # deterministic; prefetch changes nothing
    single = sherlock(features, lambda i: values[i], ["min", "min"], 30, seed=2)
    assert single.indices[:initial] == run.indices[:initial]
    assert single.indices != run.indices  # later picks believe in the pending ones


@pytest.mark.slow
def test_sherlock_predicts_a_pool_of_candidates_on_a_large_space(monkeypatch):
    features, values = _slambench()
    whole = sherlock(features, lambda i: values[i], ["min", "min"], 40, seed=3, pool=None)
    # a pool at least the space is no pool: the same samples
    same = sherlock(features, lambda i: values[i], ["min", "min"], 40, seed=3, pool=len(values))
    assert same.indices == whole.indices
    predicted: list[int] = []
    real_predict = explorers_module._Model.predict

    def counting(self, x_train, y_train, x_all):
        predicted.append(len(x_all))
        return real_predict(self, x_train, y_train, x_all)

    monkeypatch.setattr(explorers_module._Model, "predict", counting)
    pooled = sherlock(features, lambda i: values[i], ["min", "min"], 40, seed=3, pool=150)
    monkeypatch.undo()
    assert len(set(pooled.indices)) == 40
    # each fit predicts the draw and the front's one-knob neighbours, not the 1,200 open
    assert predicted and min(predicted) >= 150 and max(predicted) < 600
    again = sherlock(features, lambda i: values[i], ["min", "min"], 40, seed=3, pool=150)
    assert again.indices == pooled.indices  # the draws come from the seed
    assert _beats_chance(pooled, features, values)


def test_the_pool_holds_every_open_neighbour_of_the_front():
    grid = np.stack(np.meshgrid(*[np.arange(8.0)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    open_ = np.arange(0, len(grid), 2)  # half the space still open
    front_rows = np.array([1, 73, 300])
    pooled = explorers_module._candidate_pool(grid, open_, front_rows, 20, np.random.default_rng(0))
    assert set(pooled) <= set(open_) and len(pooled) >= 20
    assert np.all(np.diff(pooled) > 0)
    for row in front_rows:
        neighbours = open_[(grid[open_] != grid[row]).sum(axis=1) == 1]
        assert set(neighbours) <= set(pooled)


def test_a_budget_larger_than_the_space_says_so_and_tries_all_of_it():
    with pytest.warns(UserWarning, match="more than the 1224 configurations"):
        assert explorers_module.parse_budget("2000", 1224) == 1224
    # a share over 100 % is a mistake, not a large budget
    for share in ("150%", "200%"):
        with pytest.raises(UsageError, match="at most 100%"):
            explorers_module.parse_budget(share, 1224)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # exactly the space, or less: nothing to say
        assert explorers_module.parse_budget("100%", 1224) == 1224
        assert explorers_module.parse_budget("61", 1224) == 61


@pytest.mark.slow
def test_the_initial_design_is_a_quarter_of_a_small_budget():
    # bench_dse.py relies on this rule to give small budgets their own run
    sizes = {budget: initial_size(budget) for budget in (3, 10, 24, 55, 56, 245, 10_000)}
    assert sizes == {3: 4, 10: 4, 24: 6, 55: 13, 56: 14, 245: 14, 10_000: 14}
    grid = np.stack(np.meshgrid(*[np.arange(7.0)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    for budget in (10, 24):
        run = sherlock(grid, lambda i: [grid[i].sum(), -grid[i, 0]], ["min", "min"], budget)
        assert run.actions[: sizes[budget]] == ["initial"] * sizes[budget]
        assert "initial" not in run.actions[sizes[budget] :]
        assert len(run.indices) == budget


def test_sherlock_fills_the_space_while_every_sample_scores_the_same():
    # a 6x6x6 grid where nothing has been found yet: all zero scores
    grid = np.stack(np.meshgrid(*[np.arange(6.0)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    run = sherlock(grid, lambda i: [0.0, 0.0], ["max", "max"], 20, seed=0)
    assert set(run.actions) == {"initial", "expand"}
    picked = grid[run.indices]
    gaps = np.linalg.norm(picked[:, None] - picked[None], axis=2)
    np.fill_diagonal(gaps, np.inf)
    # space filling keeps 20 picks at least 2 apart; walking the candidates in order
    # (what argmax over an all-zero uncertainty did) puts picks next to each other
    assert gaps.min() >= 2.0


def test_tune_reads_each_sequence_once_and_scores_as_without_the_cache(tmp_path, monkeypatch):
    from spot_framework.datasets.synthetic import SquaresSequence

    renders = []
    real_render = SquaresSequence.render
    monkeypatch.setattr(
        SquaresSequence, "render", lambda self, i: renders.append(i) or real_render(self, i)
    )
    method = load_method("fd")
    tune_module.tune_method(method, [SQUARES], strategy="random", budget="6", out=tmp_path, seed=1)
    assert sorted(renders) == list(range(15))  # 6 configurations, one pass over 15 frames
    rows = pd.read_csv(tmp_path / "samples.csv")
    (sequence,) = open_dataset(SQUARES).sequences()
    keys = [c for c in rows.columns if c.startswith(("background.", "denoiser."))]
    configs = rows[keys].to_dict("records")
    plain = [evaluate_shared(method, [c], sequence)[0] for c in configs]  # no cache
    assert [[c.tp, c.fp, c.fn] for c in plain] == rows[["tp", "fp", "fn"]].values.tolist()


def test_tune_restarted_computes_no_sample_twice(tmp_path, monkeypatch):
    calls = []
    real = evaluator_module.evaluate_shared

    def counting(method, configurations, sequence, **kw):
        configurations = list(configurations)
        calls.append(len(configurations))
        return real(method, configurations, sequence, **kw)

    monkeypatch.setattr(evaluator_module, "evaluate_shared", counting)
    method = load_method("fd")
    first = tune_module.tune_method(
        method, [SQUARES], strategy="random", budget="6", out=tmp_path, seed=1
    )
    assert sum(calls) == 6
    calls.clear()
    again = tune_module.tune_method(
        method, [SQUARES], strategy="random", budget="6", out=tmp_path, seed=1
    )
    assert sum(calls) == 0
    assert again["sequences"] == first["sequences"]
    rows = pd.read_csv(tmp_path / "samples.csv")
    assert len(rows) == 6 and rows["key"].is_unique


@pytest.mark.parametrize(
    ("method", "extra", "message"),
    [
        ("fd", {"datasets": [SQUARES.replace("frames=15", "frames=9")]},
         "came from 'synthetic-squares:frames=15"),
        ("fd", {"protocol": "iou:0.5"}, "protocol 'final' there, 'iou:0.5' here"),
        ("fd:denoiser.shape=ellipse", {}, "denoiser.shape: 'rect' there, 'ellipse' here"),
        ("mog2", {}, "background: baseline.frame_difference there, opencv.mog2 here"),
        ("fd", {"objectives": ["precision", "recall", "seconds"]},
         "timed in shared-work batches"),
    ],
)  # fmt: skip
def test_a_rerun_that_would_score_differently_is_refused(tmp_path, method, extra, message):
    first = {"datasets": [SQUARES], "strategy": "random", "budget": "3", "out": tmp_path}
    tune_module.tune_method(load_method("fd"), **first)
    before = (tmp_path / "samples.csv").read_text()
    with pytest.raises(UsageError, match="holds the samples of another tune") as refused:
        tune_module.tune_method(load_method(method), **(first | extra))
    assert message in str(refused.value)
    assert (tmp_path / "samples.csv").read_text() == before  # nothing computed is lost


def test_two_sequences_of_one_name_from_two_datasets_are_refused(tmp_path):
    # their samples would share keys (sequence and configuration): one's scores would
    # be reported as the other's
    other = SQUARES.replace("frames=15", "frames=9")  # also named squares-0
    with pytest.raises(UsageError, match="two datasets give a sequence named 'squares-0'"):
        tune_module.tune_method(
            load_method("fd"), [SQUARES, other], strategy="random", budget="2", out=tmp_path
        )
    assert len(pd.read_csv(tmp_path / "samples.csv")) == 2  # the first one's are kept


def test_a_grid_cut_short_says_it_is_not_a_sample_of_the_space(tmp_path):
    with pytest.warns(UserWarning, match="tries the first 3 configurations in grid order"):
        tune_module.tune_method(
            load_method("fd"), [SQUARES], strategy="grid", budget="3", out=tmp_path / "a"
        )
    table = {"knobs": "knob_*", "minimise": ["time", "error"], "maximise": []}
    with pytest.warns(UserWarning, match="a budget of 12 of 1224"):
        table_module.tune_table(TABLE, strategy="grid", budget="1%", out=tmp_path / "b", **table)
    with warnings.catch_warnings(record=True) as caught:  # the whole grid, or a sample
        warnings.simplefilter("always")
        table_module.tune_table(TABLE, strategy="random", budget="1%", out=tmp_path / "c", **table)
        tune_module.tune_method(
            load_method("fd"), [SQUARES], strategy="grid", budget=None, out=tmp_path / "d"
        )
    assert not [w for w in caught if "grid order" in str(w.message)]


def test_samples_of_another_version_are_not_reused(tmp_path):
    arguments = {"datasets": [SQUARES], "strategy": "random", "budget": "2", "out": tmp_path}
    tune_module.tune_method(load_method("fd"), **arguments)
    manifest = json.loads((tmp_path / "tune.json").read_text())
    (tmp_path / "tune.json").write_text(json.dumps(manifest | {"version": "0.0.1"}))
    with pytest.raises(UsageError, match="scored by spot-framework 0.0.1, this is"):
        tune_module.tune_method(load_method("fd"), **arguments)


def test_a_rerun_that_scores_the_same_reuses_the_samples(tmp_path, monkeypatch):
    # another strategy, seed, budget or objectives, or another base value of a knob
    # that every sample sets: the same scores, reused
    arguments = {"datasets": [SQUARES], "budget": "4", "out": tmp_path}
    tune_module.tune_method(load_method("fd"), strategy="grid", **arguments)
    calls = []
    monkeypatch.setattr(
        evaluator_module, "evaluate_shared", lambda *a, **k: calls.append(a) or [], raising=True
    )
    summary = tune_module.tune_method(
        load_method("fd:background.k=3"),
        strategy="grid",
        objectives=["f1", "fp"],
        **arguments,
    )
    assert calls == [] and summary["sequences"]
    manifest = json.loads((tmp_path / "tune.json").read_text())
    assert manifest["sequences"] == {"squares-0": SQUARES} and manifest["protocol"] == "final"
    assert "k" not in manifest["stages"]["background"]["config"]  # a knob of the space


def test_seconds_samples_may_be_reused_by_a_rerun_with_seconds(tmp_path):
    arguments = {"datasets": [SQUARES], "strategy": "random", "out": tmp_path}
    timed = ["precision", "recall", "seconds"]
    tune_module.tune_method(load_method("fd"), budget="2", objectives=timed, **arguments)
    tune_module.tune_method(load_method("fd"), budget="3", objectives=timed, **arguments)
    assert json.loads((tmp_path / "tune.json").read_text())["timing"] == "alone"
    tune_module.tune_method(load_method("fd"), budget="3", **arguments)  # nothing new
    assert json.loads((tmp_path / "tune.json").read_text())["timing"] == "alone"
    tune_module.tune_method(load_method("fd"), budget="5", **arguments)  # 2 timed shared
    assert json.loads((tmp_path / "tune.json").read_text())["timing"] == "shared"
    with pytest.raises(UsageError, match="timed in shared-work batches"):
        tune_module.tune_method(load_method("fd"), budget="3", objectives=timed, **arguments)


def test_a_method_tune_and_a_table_tune_do_not_share_a_folder(tmp_path):
    table = {"knobs": "knob_*", "minimise": ["time", "error"], "maximise": [], "budget": "5"}
    table_module.tune_table(TABLE, strategy="random", out=tmp_path / "a", **table)
    before = (tmp_path / "a" / "samples.csv").read_text()
    method = {"datasets": [SQUARES], "strategy": "random", "budget": "2"}
    with pytest.raises(UsageError, match="no 'key' column"):
        tune_module.tune_method(load_method("fd"), out=tmp_path / "a", **method)
    assert (tmp_path / "a" / "samples.csv").read_text() == before  # not dropped as damaged
    tune_module.tune_method(load_method("fd"), out=tmp_path / "b", **method)
    before = (tmp_path / "b" / "samples.csv").read_text()
    with pytest.raises(UsageError, match="holds a method's tune"):
        table_module.tune_table(TABLE, strategy="random", out=tmp_path / "b", **table)
    assert (tmp_path / "b" / "samples.csv").read_text() == before


def test_samples_without_a_manifest_are_reused_with_a_warning(tmp_path):
    arguments = {"datasets": [SQUARES], "strategy": "random", "budget": "2", "out": tmp_path}
    tune_module.tune_method(load_method("fd"), **arguments)
    (tmp_path / "tune.json").unlink()  # as an earlier version left the folder
    with pytest.warns(UserWarning, match="no tune.json beside it"):
        tune_module.tune_method(load_method("fd"), **arguments)
    assert (tmp_path / "tune.json").is_file()


@pytest.mark.slow
def test_a_surrogate_per_objective_models_each_with_its_own(tmp_path, monkeypatch):
    from spot_framework.tuning import explorers

    fitted = []
    predict = explorers._Model.predict

    def spy(self, x_train, y_train, x_all):
        fitted.append(self.kind)
        return predict(self, x_train, y_train, x_all)

    monkeypatch.setattr(explorers._Model, "predict", spy)
    arguments = dict(knobs="knob_*", minimise=["time", "error"], maximise=[], budget="20")
    table_module.tune_table(
        TABLE, strategy="sherlock", out=tmp_path / "a", surrogate="rbf,rbf+rf", **arguments
    )
    assert fitted[:2] == ["rbf", "rbf+rf"] and set(fitted[::2]) == {"rbf"}
    assert set(fitted[1::2]) == {"rbf+rf"}
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["surrogate"] == "rbf,rbf+rf" and summary["seed"] == 0  # what repeats it
    fitted.clear()
    table_module.tune_table(
        TABLE, strategy="sherlock", out=tmp_path / "b", surrogate="auto", **arguments
    )
    assert fitted[0] == "auto" and set(fitted) <= {"auto", "rbf", "rbf+rf"}  # auto delegates
    assert json.loads((tmp_path / "b" / "summary.json").read_text())["surrogate"] == "auto"
    fitted.clear()
    table_module.tune_table(TABLE, strategy="sherlock", out=tmp_path / "c", **arguments)
    assert set(fitted) == {"rbf+rf"}  # the default
    assert json.loads((tmp_path / "c" / "summary.json").read_text())["surrogate"] == "rbf+rf"
    for wrong in ("rbf,rbf,rbf", "rbf,svm"):
        with pytest.raises(UsageError, match="one per objective"):
            table_module.tune_table(
                TABLE, strategy="sherlock", out=tmp_path / "b", surrogate=wrong, **arguments
            )


def test_tune_grid_writes_front_and_summary(tmp_path):
    summary = tune_module.tune_method(
        load_method("fd"), [SQUARES], strategy="grid", budget="100%", out=tmp_path
    )
    (name,) = summary["sequences"]
    assert summary["sequences"][name]["samples"] == len(space_grid(load_method("fd")))
    assert 0 <= summary["map"] <= 1
    assert (tmp_path / f"pareto-{name}.csv").is_file()


def test_tune_table_mode(tmp_path):
    summary = table_module.tune_table(
        TABLE,
        knobs="knob_*",
        minimise=["time", "error"],
        maximise=[],
        strategy="random",
        budget="5%",
        out=tmp_path,
        seed=0,
    )
    assert summary["budget"] == 61 and summary["reference_points"] == 14
    assert 0 < summary["adrs"] < 1
    assert len(pd.read_csv(tmp_path / "samples.csv")) == 61


SQUARES_B = "synthetic-squares:frames=15,size=64,squares=2,contrast=30,seed=5"


def _samples(path):
    rows = pd.read_csv(path).sort_values("key")
    return rows[["key", "tp", "fp", "fn"]].to_numpy().tolist()


@pytest.mark.parametrize("strategy", ["grid", "random", "sherlock"])
def test_tune_on_a_pool_equals_in_process(tmp_path, strategy):
    method = load_method("fd")
    runs = {}
    # jobs=2 in process as well: sherlock proposes as many per step as there are jobs
    local = {"executor": "local", "jobs": 2}
    for name, extra in (("local", local), ("pool", {"executor": "process", "jobs": 2})):
        runs[name] = tune_module.tune_method(
            method, [SQUARES], strategy=strategy, budget="8", out=tmp_path / name, seed=3, **extra
        )
    assert runs["local"]["sequences"] == runs["pool"]["sequences"]
    if strategy == "sherlock":  # what the samples depend on is in the summary
        assert runs["local"]["batch"] == runs["pool"]["batch"] == 2
        assert runs["pool"]["seed"] == 3 and runs["pool"]["surrogate"] == "rbf+rf"
    assert _samples(tmp_path / "local" / "samples.csv") == _samples(
        tmp_path / "pool" / "samples.csv"
    )


def test_reference_front_gives_adrs(tmp_path):
    method = load_method("fd")
    first = tune_module.tune_method(
        method, [SQUARES], strategy="grid", budget=None, out=tmp_path / "a"
    )
    (name,) = first["sequences"]
    own = pd.read_csv(tmp_path / "a" / f"pareto-{name}.csv")
    own[["sequence", "precision", "recall"]].to_csv(tmp_path / "same.csv", index=False)

    def against(reference):  # the same samples, scored against another reference front
        return tune_module.tune_method(
            method, [SQUARES], strategy="grid", budget=None, out=tmp_path / "a",
            reference=tmp_path / reference,
        )["sequences"][name]  # fmt: skip

    assert against("same.csv")["adrs"] == 0.0
    pd.DataFrame({"precision": [1.0], "recall": [1.0]}).to_csv(  # ideal, no sequence column
        tmp_path / "ideal.csv", index=False
    )
    front = own[["precision", "recall"]].to_numpy()
    expected = min(max(1 - p, 1 - r) for p, r in front)  # the relative shortfall from (1, 1)
    assert against("ideal.csv")["adrs"] == pytest.approx(expected) and expected > 0
    elsewhere = pd.DataFrame({"sequence": ["other-7"], "precision": [1.0], "recall": [1.0]})
    elsewhere.to_csv(tmp_path / "elsewhere.csv", index=False)
    with pytest.warns(UserWarning, match=f"no front for sequence '{name}'.*'other-7'"):
        assert "adrs" not in against("elsewhere.csv")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("precision,time\n0.5,1\n", r"ref\.csv: no column recall"),
        ("precision,recall\n0.5,0.4\n\n0.7,x\n", r"ref\.csv:4: column 'recall': 'x' is not"),
    ],
)
def test_reference_errors_name_the_file_line_and_column(tmp_path, text, message):
    (tmp_path / "ref.csv").write_text(text)
    with pytest.raises(UsageError, match=message):
        tune_module.tune_method(
            load_method("fd"),
            [SQUARES],
            strategy="grid",
            budget="1",
            out=tmp_path,
            reference=tmp_path / "ref.csv",
        )


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("knob_a,y,z\n1,3,4\n\n2,3,x\n", r"t\.csv:4: column 'z': 'x' is not a finite number$"),
        ("knob_a,y,z\n1,3,4\n2,,4\n3,,4\n", r"t\.csv:3: column 'y': '' .* \(nor are 1 more rows\)"),
        ("knob_a,y,z\nq,3,4\n", r"t\.csv:2: column 'knob_a': 'q'"),
        ("knob_a,y,z\n1,3,4\n2,3\n", r"t\.csv:3: 2 fields, the header has 3"),
        ("knob_a,y,z\n", r"t\.csv: no rows under the header"),
        ("", r"t\.csv: no header line"),
        ("knob_a,y,y,z\n1,3,3,4\n", r"t\.csv:1: column 'y' named more than once"),
    ],
)
def test_a_bad_table_is_named_by_file_and_line(tmp_path, text, message):
    (tmp_path / "t.csv").write_text(text)
    with pytest.raises(UsageError, match=message):
        table_module.tune_table(
            tmp_path / "t.csv",
            knobs="knob_*",
            minimise=["y", "z"],
            maximise=[],
            strategy="grid",
            budget=None,
            out=tmp_path / "out",
        )


def test_a_table_objective_minimised_and_maximised_at_once_is_a_usage_error(tmp_path):
    for minimise, maximise, message in (
        (["time"], ["time", "error"], "time cannot be both minimised and maximised"),
        (["time", "time"], [], "named twice"),
    ):
        with pytest.raises(UsageError, match=message):
            table_module.tune_table(
                TABLE,
                knobs="knob_*",
                minimise=minimise,
                maximise=maximise,
                strategy="grid",
                budget=None,
                out=tmp_path,
            )


def test_transfer_places_another_sequences_front_against_the_own_front(tmp_path):
    method = load_method("fd")
    tune_module.tune_method(
        method, [SQUARES], strategy="grid", budget=None, out=tmp_path / "source"
    )
    source_samples = tmp_path / "source" / "samples.csv"
    summary = tune_module.tune_method(
        method,
        [SQUARES_B],
        strategy="grid",
        budget=None,
        out=tmp_path / "target",
        transfer=source_samples,
    )
    (target,) = summary["sequences"]
    (source,) = pd.read_csv(source_samples)["sequence"].unique()
    report = summary["sequences"][target]["transfer"][source]
    source_front = pd.read_csv(tmp_path / "source" / f"pareto-{source}.csv")
    assert report["configurations"] == len(source_front)
    landed = pd.read_csv(tmp_path / "target" / "transfer.csv")
    assert len(landed) == len(source_front) and set(landed["target"]) == {target}
    own = pd.read_csv(tmp_path / "target" / f"pareto-{target}.csv")[
        ["precision", "recall"]
    ].to_numpy()
    recomputed = references_module.distance_to_front(
        landed[["precision", "recall"]].to_numpy(), own, ["max", "max"]
    )
    assert np.allclose(recomputed, landed["distance"])
    assert report["max_distance"] == pytest.approx(landed["distance"].max())
    assert report["adrs"] >= 0
    # a sequence's own front transferred to itself lands exactly on it
    itself = tune_module.tune_method(
        method,
        [SQUARES],
        strategy="grid",
        budget=None,
        out=tmp_path / "source",
        transfer=source_samples,
    )
    (name,) = itself["sequences"]
    mine = itself["sequences"][name]["transfer"][source]
    assert (
        mine["max_distance"] == 0
        and mine["adrs"] == 0
        and mine["on_own_front"] == mine["configurations"]
    )


def test_distance_to_front():
    front = np.array([[0.8, 0.4], [0.5, 0.9]])
    points = np.array([[0.8, 0.4], [0.4, 0.9], [0.9, 0.9], [0.4, 0.2]])
    got = references_module.distance_to_front(points, front, ["max", "max"])
    # on the front; 20 % short of (0.5, 0.9); beyond it;
    # (0.4, 0.2): 50 % short of (0.8, 0.4), 78 % of (0.5, 0.9)
    assert np.allclose(got, [0.0, 0.2, 0.0, 0.5])


def test_objectives_are_checked():
    assert log_module.parse_objectives("precision, fp") == ["precision", "fp"]
    with pytest.raises(UsageError, match="unknown speed"):
        log_module.parse_objectives("precision,speed")
    with pytest.raises(UsageError, match="two or more"):
        log_module.parse_objectives("recall")
    with pytest.raises(UsageError, match="sherlock explores two or three"):
        tune_module.tune_method(
            load_method("fd"),
            [SQUARES],
            strategy="sherlock",
            budget="3",
            out=Path("unused"),
            objectives=["precision", "recall", "fp", "fn"],
        )


def test_tune_minimising_false_positives(tmp_path):
    summary = tune_module.tune_method(
        load_method("fd"),
        [SQUARES],
        strategy="grid",
        budget=None,
        out=tmp_path,
        objectives=["recall", "fp"],
    )
    (name,) = summary["sequences"]
    front = pd.read_csv(tmp_path / f"pareto-{name}.csv")
    everything = pd.read_csv(tmp_path / "samples.csv")
    for _, row in front.iterrows():  # nothing sampled has more recall and fewer fp
        better = (everything["recall"] >= row["recall"]) & (everything["fp"] <= row["fp"])
        strictly = (everything["recall"] > row["recall"]) | (everything["fp"] < row["fp"])
        assert not (better & strictly).any()
    assert summary["objectives"] == {"recall": "max", "fp": "min"}


def test_the_seconds_objective_times_each_configuration_alone_and_warm(tmp_path, monkeypatch):
    # a shared-work batch gave all its configurations the batch's mean cost, and the
    # first configuration on a sequence paid for rendering its frames
    calls = []
    shared = evaluator_module.evaluate_shared

    def spy(method, configs, sequence, **kwargs):
        calls.append((len(configs), sequence._cache.passes))
        return shared(method, configs, sequence, **kwargs)

    monkeypatch.setattr(evaluator_module, "evaluate_shared", spy)
    monkeypatch.setattr(evaluator_module, "_WARMED", set())  # a process that has timed nothing
    method = load_method("fd")
    tune_module.tune_method(
        method,
        [SQUARES],
        strategy="grid",
        budget="6",
        out=tmp_path / "timed",
        objectives=["precision", "recall", "seconds"],
    )
    # the first configuration once untimed (the process's one-off costs), then each alone
    assert [size for size, _ in calls] == [1] * 7
    assert all(passes == 1 for _, passes in calls)  # frames already read, once
    seconds = pd.read_csv(tmp_path / "timed" / "samples.csv")["seconds"]
    assert seconds.nunique() == 6 and (seconds > 0).all()
    # three objectives: the first two plotted, the third as colour
    assert len(list((tmp_path / "timed").glob("pareto-*.png"))) == 1
    calls.clear()
    tune_module.tune_method(  # without it: one shared batch, one mean cost
        method, [SQUARES], strategy="grid", budget="6", out=tmp_path / "shared"
    )
    assert [size for size, _ in calls] == [6]
    assert pd.read_csv(tmp_path / "shared" / "samples.csv")["seconds"].nunique() == 1
    for frames in (12, 10):  # another sequence of the same name is warmed up too
        calls.clear()
        tune_module.tune_method(
            method,
            [SQUARES.replace("frames=15", f"frames={frames}")],
            strategy="grid",
            budget="2",
            out=tmp_path / f"frames{frames}",
            objectives=["precision", "recall", "seconds"],
        )
        assert [size for size, _ in calls] == [1] * 3


@pytest.mark.parametrize(
    ("directions", "corner"),
    [(["max", "max"], (0.4, 0.4)), (["min", "min"], (0.9, 0.9))],
)
def test_the_plotted_front_is_the_boundary_of_what_it_dominates(directions, corner):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots()
    front = np.array([[0.9, 0.4], [0.4, 0.9]])  # unsorted on purpose
    plots_module._draw_front(axis, front, directions, "front")
    path = axis.lines[0].get_path()  # the staircase as drawn, its steps spelled out
    plt.close(figure)
    vertices = [tuple(v) for v in path.vertices]
    # between two points, the corner of the region they dominate: maximised, down
    # from the first then across (the step curve of AP); minimised, across then down
    assert vertices == [(0.4, 0.9), corner, (0.9, 0.4)]


def _dominance_by_definition(points):
    keep = np.ones(len(points), bool)
    for i, point in enumerate(points):
        keep[i] = not (np.all(points <= point, axis=1) & np.any(points < point, axis=1)).any()
    return keep


def test_two_objective_pareto_mask_and_gains_match_their_definitions():
    rng = np.random.default_rng(3)
    bound = np.array([1.0, 1.1])
    for _ in range(200):
        points = rng.integers(0, 6, (int(rng.integers(0, 40)), 2)).astype(float)  # many ties
        assert np.array_equal(pareto_mask(points, ["min", "min"]), _dominance_by_definition(points))
        front = rng.random((int(rng.integers(0, 8)), 2))
        candidates = rng.random((15, 2)) * 1.2
        base = hypervolume_2d(front, ["min", "min"], bound)
        expected = [
            hypervolume_2d(np.vstack([front, c]), ["min", "min"], bound) - base for c in candidates
        ]
        assert np.allclose(hypervolume_gains_2d(front, candidates, bound), expected)


def test_the_expected_hypervolume_gain_is_the_mean_gain_over_draws_of_the_predictions():
    rng = np.random.default_rng(5)
    bound = np.array([1.2, 1.3])
    front = rng.random((5, 2))
    mean = rng.random((6, 2)) * 1.1
    std = rng.random((6, 2)) * 0.3
    std[0] = 0.0  # a sure prediction: its plain gain
    std[1, 0] = 0.0  # sure of one objective only
    exact = expected_hypervolume_gains_2d(front, mean, std, bound)
    draws = mean + std * rng.standard_normal((40_000, 6, 2))
    sampled = hypervolume_gains_2d(front, draws.reshape(-1, 2), bound).reshape(-1, 6).mean(axis=0)
    assert np.allclose(exact, sampled, rtol=0.03, atol=2e-4)
    assert np.isclose(exact[0], hypervolume_gains_2d(front, mean[:1], bound)[0])
    # no spread at all: the plain gains; more spread never lowers the expected gain
    assert np.allclose(
        expected_hypervolume_gains_2d(front, mean, np.zeros_like(std), bound),
        hypervolume_gains_2d(front, mean, bound),
    )
    assert np.all(expected_hypervolume_gains_2d(front, mean, 2 * std, bound) >= exact - 1e-12)
    empty = expected_hypervolume_gains_2d(np.zeros((0, 2)), mean, std, bound)
    assert np.all(empty > 0)


def _union_volume(points, bound):
    """The volume the points dominate under ``bound``, by definition: every cell of
    the grid their coordinates make, counted when a point is at or below its corner."""
    points = points[np.all(points < bound, axis=1)]
    if len(points) == 0:
        return 0.0
    axes = [np.unique(np.append(points[:, k], bound[k])) for k in range(points.shape[1])]
    volume = 0.0
    for corner in np.array(np.meshgrid(*[a[:-1] for a in axes], indexing="ij")).reshape(3, -1).T:
        if np.any(np.all(points <= corner, axis=1)):
            sides = [a[np.searchsorted(a, c) + 1] - c for a, c in zip(axes, corner, strict=True)]
            volume += float(np.prod(sides))
    return volume


def test_three_objective_pareto_mask_matches_its_definition():
    rng = np.random.default_rng(4)
    for _ in range(300):
        points = rng.integers(0, 4, (int(rng.integers(0, 40)), 3)).astype(float)  # ties
        assert np.array_equal(
            pareto_mask(points, ["min", "max", "min"]),
            _dominance_by_definition(points * [1, -1, 1]),
        )
    trade_off = rng.random((2000, 3))
    trade_off[:, 1] = 1 - trade_off[:, 0] + 0.01 * trade_off[:, 1]  # a large front
    mask = pareto_mask(trade_off, ["min"] * 3)
    assert mask.sum() > 500 and np.array_equal(mask, _dominance_by_definition(trade_off))


def test_three_objective_hypervolume_gains_match_the_definition():
    rng = np.random.default_rng(1)
    bound = np.array([1.0, 1.1, 1.2])
    for _ in range(30):
        front = rng.random((int(rng.integers(0, 7)), 3))
        candidates = rng.random((6, 3)) * 1.3  # some beyond the bound
        base = _union_volume(front, bound)
        expected = [_union_volume(np.vstack([front, c]), bound) - base for c in candidates]
        assert np.allclose(hypervolume_gains(front, candidates, bound), expected)
    assert np.allclose(  # two objectives: the 2-D gains
        hypervolume_gains(front[:, :2], candidates[:, :2], bound[:2]),
        hypervolume_gains_2d(front[:, :2], candidates[:, :2], bound[:2]),
    )


@pytest.mark.slow
def test_sherlock_explores_three_objectives():
    levels = np.arange(5) / 4
    x = np.array(np.meshgrid(levels, levels, levels, indexing="ij")).reshape(3, -1).T
    off = 4 * (x[:, 2] - 0.5) ** 2  # 0 on the front: every (x0, x1) with x2 = 0.5
    values = np.c_[1 + x[:, 0] + off, 1 + x[:, 1] + off, 3 - x[:, 0] - x[:, 1] + off]
    directions = ["min"] * 3
    reference = values[pareto_mask(values, directions)]
    assert len(reference) == 25

    def found(run):
        measured = run.array()
        return adrs(reference, measured[pareto_mask(measured, directions)], directions)

    run = sherlock(x, lambda i: values[i], directions, 30, seed=1)
    chance = random_search(x, lambda i: values[i], 30, seed=1)
    assert len(set(run.indices)) == 30
    assert found(run) < found(chance) / 2  # 0.047 against 0.121
    assert np.isclose(off[run.indices], 0).sum() > 2 * np.isclose(off[chance.indices], 0).sum()
    with pytest.raises(ValueError, match="'expected' step takes two"):
        sherlock(x, lambda i: values[i], directions, 30, schedule=("expected",))
    with pytest.raises(ValueError, match="two or three objectives, got 4"):
        sherlock(x, lambda i: [*values[i], 1.0], ["min"] * 4, 30)


@pytest.mark.slow
def test_sherlock_takes_the_expected_gain_step_and_refuses_an_unknown_one():
    features = np.array(np.meshgrid(np.arange(6), np.arange(6))).reshape(2, -1).T.astype(float)

    def objective(i):
        a, b = features[i]
        return [1.0 + a + 0.1 * b, 6.0 - a + 0.3 * (b - 2) ** 2]

    run = sherlock(features, objective, ["min", "min"], 20, seed=0, schedule=("expected",))
    assert "expected" in run.actions
    again = sherlock(features, objective, ["min", "min"], 20, seed=0, schedule=("expected",))
    assert again.indices == run.indices
    with pytest.raises(ValueError, match="unknown schedule step.*exploitt"):
        sherlock(features, objective, ["min", "min"], 20, schedule=("exploitt", "spread"))


@pytest.mark.parametrize("kind", get_args(Surrogate))
def test_every_surrogate_the_command_accepts_predicts(kind):
    # each name --surrogate accepts is a model: finite means that follow a smooth
    # objective, finite spreads (an unknown name once predicted NaN everywhere)
    rng = np.random.default_rng(0)
    x = rng.random((60, 2))
    y = np.sin(3 * x[:, 0]) + x[:, 1] ** 2
    mean, std = _Model(kind, seed=0).predict(x[:30], y[:30], x[30:])
    assert mean.shape == std.shape == (30,)
    assert np.isfinite(mean).all() and np.isfinite(std).all() and (std >= 0).all()
    assert np.corrcoef(mean, y[30:])[0, 1] > 0.8


def test_the_interpolants_leave_one_out_agreement_equals_refitting_without_each_sample():
    from scipy.interpolate import RBFInterpolator
    from scipy.stats import spearmanr

    rng = np.random.default_rng(1)
    x = rng.random((30, 3))
    y = np.sin(3 * x[:, 0]) + x[:, 1] ** 2 + 0.3 * rng.standard_normal(30)
    held_out = []
    for i in range(30):  # the definition: refit without sample i, predict it
        keep = np.arange(30) != i
        rbf = RBFInterpolator(x[keep], y[keep], kernel="thin_plate_spline", smoothing=0.03)
        held_out.append(rbf(x[i : i + 1])[0])
    assert rbf_loo_agreement(x, y) == pytest.approx(spearmanr(held_out, y)[0], abs=1e-9)


def test_auto_models_a_smooth_objective_by_the_interpolant_and_noise_by_both():
    rng = np.random.default_rng(0)
    x = rng.random((40, 6))
    smooth = np.exp(x @ rng.random(6))  # like a run time: smooth in the knobs
    noise = rng.standard_normal(40)
    assert rbf_loo_agreement(x, smooth) >= SMOOTH_AGREEMENT > rbf_loo_agreement(x, noise)
    assert rbf_loo_agreement(x[:20], smooth[:20]) == -1.0  # under 3 (d + 1): too few
    for y, alone in ((smooth, "rbf"), (noise, "rbf+rf")):
        auto = _Model("auto", seed=0).predict(x, y, x[:5])
        chosen = _Model(alone, seed=0).predict(x, y, x[:5])
        np.testing.assert_array_equal(auto, chosen)


@pytest.mark.parametrize("surrogate", ["rf", "rbf", "rbf+rf"])
@pytest.mark.parametrize("transform", ["rank", "scale"])
def test_sherlock_starts_from_fewer_samples_than_knobs(surrogate, transform):
    table = pd.read_csv(TABLE).iloc[:200]
    knobs = [c for c in table.columns if c.startswith("knob_")]  # six knobs
    features = np.log(table[knobs].to_numpy(float))
    values = table[["time", "error"]].to_numpy()
    run = sherlock(
        features,
        lambda i: values[i],
        ["min", "min"],
        12,
        seed=0,
        initial=3,
        surrogate=surrogate,
        transform=transform,
    )
    assert len(set(run.indices)) == 12 and run.actions[:3] == ["initial"] * 3


@pytest.mark.slow
def test_a_killed_tune_run_resumes_without_computing_a_sample_twice(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "tune"
    command = [
        sys.executable,
        "-m",
        "spot_framework.cli",
        "tune",
        "--method",
        "fd",
        "--datasets",
        "synthetic-squares:frames=80,size=160,squares=3",
        "--strategy",
        "random",
        "--budget",
        "12",
        "--seed",
        "4",
        "--out",
        str(out),
    ]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    samples = out / "samples.csv"
    deadline = time.time() + 120
    while time.time() < deadline:
        if samples.is_file() and len(samples.read_text().splitlines()) >= 3:
            break
        time.sleep(0.02)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    before = pd.read_csv(samples)
    assert 2 <= len(before) < 12, "the run was not interrupted mid-way"
    subprocess.run(command, check=True, capture_output=True)
    after = pd.read_csv(samples)
    assert len(after) == 12 and after["key"].is_unique  # appended once per computed sample
    kept = after.set_index("key").loc[before["key"], ["tp", "fp", "fn"]]
    assert kept.to_numpy().tolist() == before[["tp", "fp", "fn"]].to_numpy().tolist()


def test_a_truncated_last_sample_is_dropped_and_recomputed(tmp_path):
    method = load_method("fd")
    tune_module.tune_method(method, [SQUARES], strategy="random", budget="5", out=tmp_path, seed=2)
    samples = tmp_path / "samples.csv"
    text = samples.read_text()
    samples.write_text(text[: len(text) - 25])  # a kill in the middle of the last row
    tune_module.tune_method(method, [SQUARES], strategy="random", budget="5", out=tmp_path, seed=2)
    rows = pd.read_csv(samples)
    assert len(rows) == 5 and rows["key"].is_unique
    assert pd.read_csv(samples).equals(rows)


def test_sherlock_stops_when_the_front_stops_improving(tmp_path):
    summary = table_module.tune_table(
        TABLE,
        knobs="knob_*",
        minimise=["time", "error"],
        maximise=[],
        strategy="sherlock",
        budget="300",
        out=tmp_path,
        seed=1,
        patience=4,
    )
    rows = pd.read_csv(tmp_path / "samples.csv")
    assert 14 <= len(rows) < 300 and summary["budget"] == 300
    values = rows[["time", "error"]].to_numpy()
    for end in range(len(rows) - 4, len(rows)):  # the last four did not enter the front
        assert not pareto_mask(values[: end + 1], ["min", "min"])[-1]
    assert (
        pareto_mask(values[: len(rows) - 4], ["min", "min"])[-1]
        or rows["action"].iloc[-5] == "initial"
    )


def test_precision_recall_fronts_are_drawn_with_recall_on_x():
    samples = np.array([[0.9, 0.2], [0.5, 0.7]])  # (precision, recall)
    labels, directions, (drawn,) = plots_module._recall_on_x(
        ["precision", "recall"], ["max", "max"], samples
    )
    assert labels == ["recall", "precision"] and drawn.tolist() == [[0.2, 0.9], [0.7, 0.5]]
    other, _, (same,) = plots_module._recall_on_x(["time", "error"], ["min", "min"], samples)
    assert other == ["time", "error"] and same.tolist() == samples.tolist()


def test_a_resumed_sherlock_tune_reuses_finished_sequences_without_replaying(tmp_path, monkeypatch):
    method = load_method("fd")
    arguments = {"strategy": "sherlock", "budget": "16", "out": tmp_path, "seed": 2}
    first = tune_module.tune_method(method, [SQUARES], **arguments)
    assert (tmp_path / "explored.json").is_file()

    def refuse(*args, **kwargs):
        raise AssertionError("the explorer ran again")

    monkeypatch.setattr(tune_module, "explore", refuse)
    again = tune_module.tune_method(method, [SQUARES], **arguments)
    assert again["sequences"] == first["sequences"]
    # other settings are another exploration: it runs
    with pytest.raises(AssertionError, match="explorer ran again"):
        tune_module.tune_method(method, [SQUARES], **{**arguments, "seed": 3})
