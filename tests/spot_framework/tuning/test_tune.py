"""Tuning: a method's tune, from options to its outputs."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import pandas as pd
import pytest

from spot_framework.bench import run_cell
from spot_framework.datasets import open_dataset
from spot_framework.errors import UsageError
from spot_framework.methods import load_method, space_grid
from spot_framework.scoring.settings import Scoring
from spot_framework.tuning import log as log_module
from spot_framework.tuning import tune as tune_module
from spot_framework.tuning.settings import ExplorerSettings, TuneTargets

TABLE = Path(__file__).parents[3] / "benchmarks" / "data" / "slambench_orbslam2.csv"


SQUARES = "synthetic-squares:frames=15,size=64,squares=2,contrast=30"


PARTIAL_GRID = "ignore:--strategy grid with a budget"


# the tests cut grids short to stay small; the warning that says so is tested below
pytestmark = pytest.mark.filterwarnings(PARTIAL_GRID)


SQUARES_B = "synthetic-squares:frames=15,size=64,squares=2,contrast=30,seed=5"


def test_a_tune_stopped_on_its_second_sequence_leaves_the_first_ones_summary(
    tune_flat, tmp_path, monkeypatch
):
    real = tune_module.open_dataset

    def stopping(spec):
        if spec == SQUARES_B:
            raise KeyboardInterrupt  # Ctrl-C while the second sequence starts
        return real(spec)

    arguments = {"strategy": "random", "budget": "2", "out": tmp_path}
    tune_flat(load_method("fd"), [SQUARES_B], **arguments)  # an earlier run
    monkeypatch.setattr(tune_module, "open_dataset", stopping)
    with pytest.raises(KeyboardInterrupt):
        tune_flat(load_method("fd"), [SQUARES, SQUARES_B], **arguments)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["complete"] is False
    assert list(summary["sequences"]) == ["squares-0"]  # not the earlier run's squares-5
    monkeypatch.undo()
    done = tune_flat(load_method("fd"), [SQUARES, SQUARES_B], **arguments)
    assert done["complete"] is True and len(done["sequences"]) == 2


def test_tune_scores_with_the_size_limit_it_is_given(tmp_path):
    method = load_method("fd")
    (sequence,) = open_dataset(SQUARES).sequences()
    summaries = {}
    for limit in (None, 3.0):
        out = tmp_path / str(limit)
        summaries[limit] = tune_module.tune_method(
            method,
            [SQUARES],
            out=out,
            explorer=ExplorerSettings(strategy="random", budget="4"),
            scoring=Scoring(max_size=limit),
        )
        rows = pd.read_csv(out / "samples.csv")
        for _, row in rows.iterrows():
            config = {k: int(row[k]) for k in method.spec.space}
            alone = run_cell(
                method.with_overrides(config),
                sequence,
                dataset="t",
                scoring=Scoring(max_size=limit),
            )
            assert (row["tp"], row["fp"], row["fn"]) == (
                alone.scores["tp"],
                alone.scores["fp"],
                alone.scores["fn"],
            )
    # squares of 6 px: a 3 px limit turns their detections into false positives
    assert summaries[3.0]["sequences"] != summaries[None]["sequences"]
    assert summaries[3.0]["max_size"] == 3.0
    with pytest.raises(UsageError, match="--max-size None there, 3.0 here"):
        tune_module.tune_method(
            method,
            [SQUARES],
            out=tmp_path / "None",
            explorer=ExplorerSettings(strategy="random", budget="4"),
            scoring=Scoring(max_size=3.0),
        )


@pytest.mark.slow
def test_a_grid_cut_short_says_it_is_not_a_sample_of_the_space(table_flat, tmp_path):
    with pytest.warns(UserWarning, match="tries the first 3 configurations in grid order"):
        tune_module.tune_method(
            load_method("fd"),
            [SQUARES],
            out=tmp_path / "a",
            explorer=ExplorerSettings(strategy="grid", budget="3"),
        )
    table = {"knobs": "knob_*", "minimise": ["time", "error"], "maximise": []}
    with pytest.warns(UserWarning, match="a budget of 12 of 1224"):
        table_flat(TABLE, strategy="grid", budget="1%", out=tmp_path / "b", **table)
    with warnings.catch_warnings(record=True) as caught:  # the whole grid, or a sample
        warnings.simplefilter("always")
        table_flat(TABLE, strategy="random", budget="1%", out=tmp_path / "c", **table)
        tune_module.tune_method(
            load_method("fd"),
            [SQUARES],
            out=tmp_path / "d",
            explorer=ExplorerSettings(strategy="grid", budget=None),
        )
    assert not [w for w in caught if "grid order" in str(w.message)]


def test_tune_grid_writes_front_and_summary(tmp_path):
    summary = tune_module.tune_method(
        load_method("fd"),
        [SQUARES],
        out=tmp_path,
        explorer=ExplorerSettings(strategy="grid", budget="100%"),
    )
    (name,) = summary["sequences"]
    assert summary["sequences"][name]["samples"] == len(space_grid(load_method("fd")))
    assert 0 <= summary["map"] <= 1
    assert (tmp_path / f"pareto-{name}.csv").is_file()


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
            out=Path("unused"),
            explorer=ExplorerSettings(strategy="sherlock", budget="3"),
            targets=TuneTargets(objectives=tuple(["precision", "recall", "fp", "fn"])),
        )


def test_tune_minimising_false_positives(tmp_path):
    summary = tune_module.tune_method(
        load_method("fd"),
        [SQUARES],
        out=tmp_path,
        explorer=ExplorerSettings(strategy="grid", budget=None),
        targets=TuneTargets(objectives=tuple(["recall", "fp"])),
    )
    (name,) = summary["sequences"]
    front = pd.read_csv(tmp_path / f"pareto-{name}.csv")
    everything = pd.read_csv(tmp_path / "samples.csv")
    for _, row in front.iterrows():  # nothing sampled has more recall and fewer fp
        better = (everything["recall"] >= row["recall"]) & (everything["fp"] <= row["fp"])
        strictly = (everything["recall"] > row["recall"]) | (everything["fp"] < row["fp"])
        assert not (better & strictly).any()
    assert summary["objectives"] == {"recall": "max", "fp": "min"}


def test_the_defaults_are_sample_0_scored_as_run_scores_them(tmp_path, capsys):
    from spot_framework.cli import main

    # fd's defaults (threshold 10, k 1, kernel 5) lie past the grid's first two samples
    main(["tune", "--method", "fd", "--datasets", SQUARES, "--budget", "2", "--out", str(tmp_path)])
    printed = capsys.readouterr()
    summary = json.loads((tmp_path / "summary.json").read_text())
    entry = summary["sequences"]["squares-0"]
    defaults = entry["defaults"]
    assert defaults["configuration"] == {
        "background.threshold": 10, "background.k": 1, "denoiser.kernel": 5,
    }  # fmt: skip
    assert defaults["in_space"]
    # the same counts as a run of fd at its defaults
    sequence = next(open_dataset(SQUARES).sequences())
    cell = run_cell(load_method("fd"), sequence, dataset=SQUARES, scoring=Scoring())
    assert defaults["f1"] == pytest.approx(cell.scores["f1"])
    samples = pd.read_csv(tmp_path / "samples.csv")
    assert len(samples) == 3  # the defaults, then the two of the budget
    # the best is printed as an override to paste
    best = entry["best_f1_configuration"]
    override = ",".join(f"{k}={v}" for k, v in best.items())
    assert f"as --methods:\n  'fd:{override}'" in printed.out
    assert "the defaults' " in printed.out


def test_a_best_configuration_at_the_edge_of_its_range_is_warned_of():
    method = load_method("fd")
    # threshold 5 is the grid's first value, but 0 is still a valid threshold
    assert tune_module._at_edge({"background.threshold": 5}, method) == ["background.threshold"]
    # k 1 is the grid's first value and the option's own least: no optimum beyond it
    assert tune_module._at_edge({"background.k": 1}, method) == []
    assert tune_module._at_edge({"background.threshold": 30}, method) == []


def test_tune_space_names_a_space_of_the_method(tmp_path, capsys):
    from spot_framework.cli import main

    with pytest.raises(SystemExit) as exited:
        main(["tune", "--method", "fd", "--space", "thesis", "--out", str(tmp_path / "a")])
    assert exited.value.code == 2
    assert "method 'fd' has no space 'thesis' (its spaces: none)" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exited:
        main(["tune-table", str(TABLE), "--space", "thesis", "--minimise", "time"])
    assert exited.value.code == 2
    assert "No such option '--space'" in capsys.readouterr().err
