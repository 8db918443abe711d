"""Tuning: the sample log and its manifest: a resumed tune computes no sample twice,
and never reuses one scored otherwise."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from spot_framework.errors import UsageError
from spot_framework.methods import load_method
from spot_framework.tuning import evaluator as evaluator_module
from spot_framework.tuning import tune as tune_module
from spot_framework.tuning.settings import ExplorerSettings

TABLE = Path(__file__).parents[3] / "benchmarks" / "data" / "slambench_orbslam2.csv"


SQUARES = "synthetic-squares:frames=15,size=64,squares=2,contrast=30"


PARTIAL_GRID = "ignore:--strategy grid with a budget"


# the tests cut grids short to stay small; the warning that says so is tested below
pytestmark = pytest.mark.filterwarnings(PARTIAL_GRID)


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
        method,
        [SQUARES],
        out=tmp_path,
        explorer=ExplorerSettings(strategy="random", budget="6", seed=1),
    )
    assert sum(calls) == 7  # the defaults (sample 0) and the 6 drawn
    calls.clear()
    again = tune_module.tune_method(
        method,
        [SQUARES],
        out=tmp_path,
        explorer=ExplorerSettings(strategy="random", budget="6", seed=1),
    )
    assert sum(calls) == 0
    assert again["sequences"] == first["sequences"]
    rows = pd.read_csv(tmp_path / "samples.csv")
    assert len(rows) == 7 and rows["key"].is_unique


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
def test_a_rerun_that_would_score_differently_is_refused(
    tune_flat, tmp_path, method, extra, message
):
    first = {"datasets": [SQUARES], "strategy": "random", "budget": "3", "out": tmp_path}
    tune_flat(load_method("fd"), **first)
    before = (tmp_path / "samples.csv").read_text()
    with pytest.raises(UsageError, match="holds the samples of another tune") as refused:
        tune_flat(load_method(method), **(first | extra))
    assert message in str(refused.value)
    assert (tmp_path / "samples.csv").read_text() == before  # nothing computed is lost


def test_two_sequences_of_one_name_from_two_datasets_are_refused(tmp_path):
    # their samples would share keys (sequence and configuration): one's scores would
    # be reported as the other's
    other = SQUARES.replace("frames=15", "frames=9")  # also named squares-0
    with pytest.raises(UsageError, match="two datasets give a sequence named 'squares-0'"):
        tune_module.tune_method(
            load_method("fd"),
            [SQUARES, other],
            out=tmp_path,
            explorer=ExplorerSettings(strategy="random", budget="2"),
        )
    # the first one's are kept: its defaults and its two samples
    assert len(pd.read_csv(tmp_path / "samples.csv")) == 3


def test_samples_of_another_version_are_not_reused(tune_flat, tmp_path):
    arguments = {"datasets": [SQUARES], "strategy": "random", "budget": "2", "out": tmp_path}
    tune_flat(load_method("fd"), **arguments)
    manifest = json.loads((tmp_path / "tune.json").read_text())
    (tmp_path / "tune.json").write_text(json.dumps(manifest | {"version": "0.0.1"}))
    with pytest.raises(UsageError, match="scored by spot-framework 0.0.1, this is"):
        tune_flat(load_method("fd"), **arguments)


def test_a_rerun_that_scores_the_same_reuses_the_samples(tune_flat, tmp_path, monkeypatch):
    # another strategy, seed, budget or objectives, or another base value of a knob
    # that every sample sets: the same scores, reused
    arguments = {"datasets": [SQUARES], "budget": "4", "out": tmp_path}
    tune_flat(load_method("fd"), strategy="grid", **arguments)
    calls = []
    real = evaluator_module.evaluate_shared

    def counting(method, configurations, sequence, **kw):
        configurations = list(configurations)
        calls.extend(configurations)
        return real(method, configurations, sequence, **kw)

    monkeypatch.setattr(evaluator_module, "evaluate_shared", counting, raising=True)
    summary = tune_flat(
        load_method("fd:background.k=3"),
        strategy="grid",
        objectives=["f1", "fp"],
        **arguments,
    )
    # only the new defaults (k 3) are scored: every sample of the grid is reused
    assert [c["background.k"] for c in calls] == [3] and summary["sequences"]
    manifest = json.loads((tmp_path / "tune.json").read_text())
    assert manifest["sequences"] == {"squares-0": SQUARES} and manifest["protocol"] == "final"
    assert "k" not in manifest["stages"]["background"]["config"]  # a knob of the space


def test_seconds_samples_may_be_reused_by_a_rerun_with_seconds(tune_flat, tmp_path):
    arguments = {"datasets": [SQUARES], "strategy": "random", "out": tmp_path}
    timed = ["precision", "recall", "seconds"]
    tune_flat(load_method("fd"), budget="2", objectives=timed, **arguments)
    tune_flat(load_method("fd"), budget="3", objectives=timed, **arguments)
    assert json.loads((tmp_path / "tune.json").read_text())["timing"] == "alone"
    tune_flat(load_method("fd"), budget="3", **arguments)  # nothing new
    assert json.loads((tmp_path / "tune.json").read_text())["timing"] == "alone"
    tune_flat(load_method("fd"), budget="5", **arguments)  # 2 timed shared
    assert json.loads((tmp_path / "tune.json").read_text())["timing"] == "shared"
    with pytest.raises(UsageError, match="timed in shared-work batches"):
        tune_flat(load_method("fd"), budget="3", objectives=timed, **arguments)


def test_a_method_tune_and_a_table_tune_do_not_share_a_folder(table_flat, tune_flat, tmp_path):
    table = {"knobs": "knob_*", "minimise": ["time", "error"], "maximise": [], "budget": "5"}
    table_flat(TABLE, strategy="random", out=tmp_path / "a", **table)
    before = (tmp_path / "a" / "samples.csv").read_text()
    method = {"datasets": [SQUARES], "strategy": "random", "budget": "2"}
    with pytest.raises(UsageError, match="no 'key' column"):
        tune_flat(load_method("fd"), out=tmp_path / "a", **method)
    assert (tmp_path / "a" / "samples.csv").read_text() == before  # not dropped as damaged
    tune_flat(load_method("fd"), out=tmp_path / "b", **method)
    before = (tmp_path / "b" / "samples.csv").read_text()
    with pytest.raises(UsageError, match="holds a method's tune"):
        table_flat(TABLE, strategy="random", out=tmp_path / "b", **table)
    assert (tmp_path / "b" / "samples.csv").read_text() == before


def test_samples_without_a_manifest_are_reused_with_a_warning(tune_flat, tmp_path):
    arguments = {"datasets": [SQUARES], "strategy": "random", "budget": "2", "out": tmp_path}
    tune_flat(load_method("fd"), **arguments)
    (tmp_path / "tune.json").unlink()  # as an earlier version left the folder
    with pytest.warns(UserWarning, match="no tune.json beside it"):
        tune_flat(load_method("fd"), **arguments)
    assert (tmp_path / "tune.json").is_file()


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
    # appended once per computed sample: the defaults and the 12 drawn
    assert len(after) == 13 and after["key"].is_unique
    kept = after.set_index("key").loc[before["key"], ["tp", "fp", "fn"]]
    assert kept.to_numpy().tolist() == before[["tp", "fp", "fn"]].to_numpy().tolist()


def test_a_truncated_last_sample_is_dropped_and_recomputed(tmp_path):
    method = load_method("fd")
    tune_module.tune_method(
        method,
        [SQUARES],
        out=tmp_path,
        explorer=ExplorerSettings(strategy="random", budget="5", seed=2),
    )
    samples = tmp_path / "samples.csv"
    text = samples.read_text()
    samples.write_text(text[: len(text) - 25])  # a kill in the middle of the last row
    tune_module.tune_method(
        method,
        [SQUARES],
        out=tmp_path,
        explorer=ExplorerSettings(strategy="random", budget="5", seed=2),
    )
    rows = pd.read_csv(samples)
    assert len(rows) == 6 and rows["key"].is_unique  # the defaults and the 5
    assert pd.read_csv(samples).equals(rows)


@pytest.mark.slow
def test_a_resumed_sherlock_tune_reuses_finished_sequences_without_replaying(
    tune_flat, tmp_path, monkeypatch
):
    method = load_method("fd")
    arguments = {"strategy": "sherlock", "budget": "16", "out": tmp_path, "seed": 2}
    first = tune_flat(method, [SQUARES], **arguments)
    assert (tmp_path / "explored.json").is_file()

    def refuse(*args, **kwargs):
        raise AssertionError("the explorer ran again")

    monkeypatch.setattr(tune_module, "explore", refuse)
    again = tune_flat(method, [SQUARES], **arguments)
    assert again["sequences"] == first["sequences"]
    # other settings are another exploration: it runs
    with pytest.raises(AssertionError, match="explorer ran again"):
        tune_flat(method, [SQUARES], **{**arguments, "seed": 3})
