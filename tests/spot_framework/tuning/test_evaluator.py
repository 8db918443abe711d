"""Tuning: scoring configurations in process and on pools; what fails, fails alone."""

from __future__ import annotations

import types
import warnings
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from spot_framework.bench import run_cell
from spot_framework.datasets import open_dataset
from spot_framework.jobs import Execution
from spot_framework.methods import load_method, space_grid
from spot_framework.registry import build_catalogue, use_catalogue
from spot_framework.tuning import evaluator as evaluator_module
from spot_framework.tuning import tune as tune_module
from spot_framework.tuning.grid import evaluate_shared
from spot_framework.tuning.settings import ExplorerSettings, TuneTargets

SQUARES = "synthetic-squares:frames=15,size=64,squares=2,contrast=30"


PARTIAL_GRID = "ignore:--strategy grid with a budget"


# the tests cut grids short to stay small; the warning that says so is tested below
pytestmark = pytest.mark.filterwarnings(PARTIAL_GRID)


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
    """A method file: ``stage`` as background, over thresholds 10 and 30, kernels 1 and 3
    (its defaults, threshold 10 and kernel 3, among them: a tune's sample 0 is one of
    the grid's)."""
    toml = folder / f"{name}.toml"
    toml.write_text(
        f'name = "{name}"\n[preprocessor]\nuse = "generic.gray"\n'
        f'[background]\nuse = "{stage}"\nthreshold = 10\n'
        '[denoiser]\nuse = "generic.morphology"\nkernel = 3\n'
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


def _pool_grid_command(toml: Path, out: Path) -> list[str]:
    """``spot-bench tune``: the whole grid of ``toml`` on SQUARES, on a 2-worker pool."""
    import sys

    command = [sys.executable, "-m", "spot_framework.cli", "tune", "--method", str(toml)]
    command += ["--datasets", SQUARES, "--strategy", "grid", "--budget", "100%", "--jobs", "2"]
    return command + ["--out", str(out)]


def _samples(path):
    rows = pd.read_csv(path).sort_values("key")
    return rows[["key", "tp", "fp", "fn"]].to_numpy().tolist()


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
            assert (counts.tp, counts.fp, counts.fn) == (
                alone.scores["tp"],
                alone.scores["fp"],
                alone.scores["fn"],
            ), config
        assert shared[0].tp > 0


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
            assert (counts.tp, counts.fp, counts.fn) == (
                alone.scores["tp"],
                alone.scores["fp"],
                alone.scores["fn"],
            ), config


def test_a_tune_goes_on_past_raising_configurations_and_names_them(tmp_path):
    with _raising_catalogue():
        toml = _failing_method(tmp_path, "raises", "test.raises_above")
        method = load_method(str(toml))
        with pytest.warns(UserWarning, match="failed .*boom on frame 6") as caught:
            tune_module.tune_method(
                method,
                [SQUARES],
                out=tmp_path,
                explorer=ExplorerSettings(strategy="grid", budget="100%"),
            )
    samples = pd.read_csv(tmp_path / "samples.csv")
    assert len(samples) == len(space_grid(method))
    raised = samples["background.threshold"] > 20
    assert len([w for w in caught if "boom on frame 6" in str(w.message)]) == raised.sum()
    # scored as the failed runs they are: recall only from the frames before the failure
    assert samples.loc[raised, "recall"].max() < samples.loc[~raised, "recall"].max()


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
                    out=tmp_path / "out",
                    explorer=ExplorerSettings(strategy="grid", budget="100%"),
                    execution=Execution(f"dask://{cluster.scheduler_address}", 2),
                )
    assert len([w for w in caught if "killed its worker" in str(w.message)]) == 2
    samples = pd.read_csv(tmp_path / "out" / "samples.csv")
    assert len(samples) == 4
    died = samples[samples["background.threshold"] > 20]
    assert (died["tp"] == 0).all() and (died["fn"] > 0).all()
    assert (samples[samples["background.threshold"] < 20]["recall"] > 0).all()


def test_a_batch_submitted_to_a_pool_already_broken_runs_on_a_fresh_one(
    tune_flat, tmp_path, monkeypatch, broken_on_submit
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
        tune_flat(
            method, [SQUARES], strategy="grid", budget="8", out=tmp_path / "pool", seed=3, **pool
        )
    assert len(made) == 2  # two batches of 4: the second found the pool broken
    monkeypatch.undo()
    local = {"executor": "local", "jobs": 2}
    tune_flat(
        method, [SQUARES], strategy="grid", budget="8", out=tmp_path / "local", seed=3, **local
    )
    assert _samples(tmp_path / "pool" / "samples.csv") == _samples(
        tmp_path / "local" / "samples.csv"
    )
    assert len(_samples(tmp_path / "pool" / "samples.csv")) == 9  # and the defaults


def test_tune_reads_each_sequence_once_and_scores_as_without_the_cache(tmp_path, monkeypatch):
    from spot_framework.datasets.synthetic import SquaresSequence

    renders = []
    real_render = SquaresSequence.render
    monkeypatch.setattr(
        SquaresSequence, "render", lambda self, i: renders.append(i) or real_render(self, i)
    )
    method = load_method("fd")
    tune_module.tune_method(
        method,
        [SQUARES],
        out=tmp_path,
        explorer=ExplorerSettings(strategy="random", budget="6", seed=1),
    )
    assert sorted(renders) == list(range(15))  # 6 configurations, one pass over 15 frames
    rows = pd.read_csv(tmp_path / "samples.csv")
    (sequence,) = open_dataset(SQUARES).sequences()
    keys = [c for c in rows.columns if c.startswith(("background.", "denoiser."))]
    configs = rows[keys].to_dict("records")
    plain = [evaluate_shared(method, [c], sequence)[0] for c in configs]  # no cache
    assert [[c.tp, c.fp, c.fn] for c in plain] == rows[["tp", "fp", "fn"]].values.tolist()


@pytest.mark.slow
@pytest.mark.parametrize("strategy", ["grid", "random", "sherlock"])
def test_tune_on_a_pool_equals_in_process(tune_flat, tmp_path, strategy):
    method = load_method("fd")
    runs = {}
    # jobs=2 in process as well: sherlock proposes as many per step as there are jobs
    local = {"executor": "local", "jobs": 2}
    for name, extra in (("local", local), ("pool", {"executor": "process", "jobs": 2})):
        runs[name] = tune_flat(
            method, [SQUARES], strategy=strategy, budget="8", out=tmp_path / name, seed=3, **extra
        )
    assert runs["local"]["sequences"] == runs["pool"]["sequences"]
    if strategy == "sherlock":  # what the samples depend on is in the summary
        assert runs["local"]["batch"] == runs["pool"]["batch"] == 2
        assert runs["pool"]["seed"] == 3 and runs["pool"]["surrogate"] == "rbf+rf"
    assert _samples(tmp_path / "local" / "samples.csv") == _samples(
        tmp_path / "pool" / "samples.csv"
    )


@pytest.mark.slow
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
        out=tmp_path / "timed",
        explorer=ExplorerSettings(strategy="grid", budget="6"),
        targets=TuneTargets(objectives=tuple(["precision", "recall", "seconds"])),
    )
    # the first configuration once untimed (the process's one-off costs), then each
    # alone: the defaults (sample 0, outside the grid's first 6) and the 6
    assert [size for size, _ in calls] == [1] * 8
    assert all(passes == 1 for _, passes in calls)  # frames already read, once
    seconds = pd.read_csv(tmp_path / "timed" / "samples.csv")["seconds"]
    assert seconds.nunique() == 7 and (seconds > 0).all()
    # three objectives: the first two plotted, the third as colour
    assert len(list((tmp_path / "timed").glob("pareto-*.png"))) == 1
    calls.clear()
    tune_module.tune_method(
        method,
        [SQUARES],
        out=tmp_path / "shared",
        explorer=ExplorerSettings(strategy="grid", budget="6"),
    )
    assert [size for size, _ in calls] == [1, 6]  # the defaults, then the grid's batch
    assert pd.read_csv(tmp_path / "shared" / "samples.csv")["seconds"].nunique() == 2
    for frames in (12, 10):  # another sequence of the same name is warmed up too
        calls.clear()
        tune_module.tune_method(
            method,
            [SQUARES.replace("frames=15", f"frames={frames}")],
            out=tmp_path / f"frames{frames}",
            explorer=ExplorerSettings(strategy="grid", budget="2"),
            targets=TuneTargets(objectives=tuple(["precision", "recall", "seconds"])),
        )
        assert [size for size, _ in calls] == [1] * 4
