"""Tuning: the explorers (random, sherlock) and their surrogate models."""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import get_args

import numpy as np
import pandas as pd
import pytest

from spot_framework.errors import UsageError
from spot_framework.tuning import explorers as explorers_module
from spot_framework.tuning.explorers import (
    SMOOTH_AGREEMENT,
    Surrogate,
    _Model,
    initial_size,
    random_search,
    rbf_loo_agreement,
    sherlock,
)
from spot_framework.tuning.pareto import (
    adrs,
    pareto_mask,
)
from spot_framework.tuning.settings import SherlockOptions

TABLE = Path(__file__).parents[3] / "benchmarks" / "data" / "slambench_orbslam2.csv"


PARTIAL_GRID = "ignore:--strategy grid with a budget"


# the tests cut grids short to stay small; the warning that says so is tested below
pytestmark = pytest.mark.filterwarnings(PARTIAL_GRID)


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
    a = sherlock(
        features, lambda i: values[i], ["min", "min"], 40, SherlockOptions(seed=3)
    )  # the defaults
    assert len(set(a.indices)) == 40 and _beats_chance(a, features, values)
    # the same seed, the same samples (a short run shows it: each step depends on all before)
    short, again = (
        sherlock(features, lambda i: values[i], ["min", "min"], 12, SherlockOptions(seed=3))
        for _ in range(2)
    )
    assert short.indices == again.indices


@pytest.mark.slow
def test_sherlock_batches_are_distinct_proposals_scored_together():
    table = pd.read_csv(TABLE)
    knobs = [c for c in table.columns if c.startswith("knob_")]
    features = np.log(table[knobs].to_numpy(float))
    values = table[["time", "error"]].to_numpy()
    told: list[list[int]] = []
    run = sherlock(
        features,
        lambda i: values[i],
        ["min", "min"],
        30,
        SherlockOptions(seed=2, batch=3),
        prefetch=told.append,
    )
    assert len(run.indices) == len(set(run.indices)) == 30
    initial = run.actions.count("initial")
    assert told[0] == run.indices[:initial]  # the initial design, then batches of 3
    assert [len(b) for b in told[1:]] == [3] * ((30 - initial) // 3) + (
        [(30 - initial) % 3] if (30 - initial) % 3 > 1 else []
    )
    assert [i for b in told[1:] for i in b] == run.indices[initial : initial + 3 * len(told[1:])]
    again = sherlock(
        features, lambda i: values[i], ["min", "min"], 30, SherlockOptions(seed=2, batch=3)
    )
    assert again.indices == run.indices  # deterministic; prefetch changes nothing
    single = sherlock(features, lambda i: values[i], ["min", "min"], 30, SherlockOptions(seed=2))
    assert single.indices[:initial] == run.indices[:initial]
    assert single.indices != run.indices  # later picks believe in the pending ones


@pytest.mark.slow
def test_sherlock_predicts_a_pool_of_candidates_on_a_large_space(monkeypatch):
    features, values = _slambench()
    whole = sherlock(
        features, lambda i: values[i], ["min", "min"], 12, SherlockOptions(seed=3, pool=None)
    )
    # a pool at least the space is no pool: the same samples
    same = sherlock(
        features, lambda i: values[i], ["min", "min"], 12, SherlockOptions(seed=3, pool=len(values))
    )
    assert same.indices == whole.indices
    predicted: list[int] = []
    real_predict = explorers_module._Model.predict

    def counting(self, x_train, y_train, x_all):
        predicted.append(len(x_all))
        return real_predict(self, x_train, y_train, x_all)

    monkeypatch.setattr(explorers_module._Model, "predict", counting)
    pooled = sherlock(
        features, lambda i: values[i], ["min", "min"], 40, SherlockOptions(seed=3, pool=150)
    )
    monkeypatch.undo()
    assert len(set(pooled.indices)) == 40
    # each fit predicts the draw and the front's one-knob neighbours, not the 1,200 open
    assert predicted and min(predicted) >= 150 and max(predicted) < 600
    assert _beats_chance(pooled, features, values)
    # the draws come from the seed (a short run is enough to see it)
    first, again = (
        sherlock(
            features, lambda i: values[i], ["min", "min"], 12, SherlockOptions(seed=3, pool=150)
        )
        for _ in range(2)
    )
    assert first.indices == again.indices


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


@pytest.mark.slow
def test_sherlock_fills_the_space_while_every_sample_scores_the_same():
    # a 6x6x6 grid where nothing has been found yet: all zero scores
    grid = np.stack(np.meshgrid(*[np.arange(6.0)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    run = sherlock(grid, lambda i: [0.0, 0.0], ["max", "max"], 20, SherlockOptions(seed=0))
    assert set(run.actions) == {"initial", "expand"}
    picked = grid[run.indices]
    gaps = np.linalg.norm(picked[:, None] - picked[None], axis=2)
    np.fill_diagonal(gaps, np.inf)
    # space filling keeps 20 picks at least 2 apart; walking the candidates in order
    # (what argmax over an all-zero uncertainty did) puts picks next to each other
    assert gaps.min() >= 2.0


@pytest.mark.slow
def test_a_surrogate_per_objective_models_each_with_its_own(table_flat, tmp_path, monkeypatch):
    from spot_framework.tuning import explorers

    fitted = []
    predict = explorers._Model.predict

    def spy(self, x_train, y_train, x_all):
        fitted.append(self.kind)
        return predict(self, x_train, y_train, x_all)

    monkeypatch.setattr(explorers._Model, "predict", spy)
    arguments = dict(knobs="knob_*", minimise=["time", "error"], maximise=[], budget="20")
    table_flat(TABLE, strategy="sherlock", out=tmp_path / "a", surrogate="rbf,rbf+rf", **arguments)
    assert fitted[:2] == ["rbf", "rbf+rf"] and set(fitted[::2]) == {"rbf"}
    assert set(fitted[1::2]) == {"rbf+rf"}
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["surrogate"] == "rbf,rbf+rf" and summary["seed"] == 0  # what repeats it
    fitted.clear()
    table_flat(TABLE, strategy="sherlock", out=tmp_path / "b", surrogate="auto", **arguments)
    assert fitted[0] == "auto" and set(fitted) <= {"auto", "rbf", "rbf+rf"}  # auto delegates
    assert json.loads((tmp_path / "b" / "summary.json").read_text())["surrogate"] == "auto"
    fitted.clear()
    table_flat(TABLE, strategy="sherlock", out=tmp_path / "c", **arguments)
    assert set(fitted) == {"rbf+rf"}  # the default
    assert json.loads((tmp_path / "c" / "summary.json").read_text())["surrogate"] == "rbf+rf"
    for wrong in ("rbf,rbf,rbf", "rbf,svm"):
        with pytest.raises(UsageError, match="one per objective"):
            table_flat(TABLE, strategy="sherlock", out=tmp_path / "b", surrogate=wrong, **arguments)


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

    run = sherlock(x, lambda i: values[i], directions, 30, SherlockOptions(seed=1))
    chance = random_search(x, lambda i: values[i], 30, seed=1)
    assert len(set(run.indices)) == 30
    assert found(run) < found(chance) / 2  # 0.047 against 0.121
    assert np.isclose(off[run.indices], 0).sum() > 2 * np.isclose(off[chance.indices], 0).sum()
    with pytest.raises(ValueError, match="'expected' step takes two"):
        sherlock(x, lambda i: values[i], directions, 30, SherlockOptions(schedule=("expected",)))
    with pytest.raises(ValueError, match="two or three objectives, got 4"):
        sherlock(x, lambda i: [*values[i], 1.0], ["min"] * 4, 30)


@pytest.mark.slow
def test_sherlock_takes_the_expected_gain_step_and_refuses_an_unknown_one():
    features = np.array(np.meshgrid(np.arange(6), np.arange(6))).reshape(2, -1).T.astype(float)

    def objective(i):
        a, b = features[i]
        return [1.0 + a + 0.1 * b, 6.0 - a + 0.3 * (b - 2) ** 2]

    run = sherlock(
        features, objective, ["min", "min"], 20, SherlockOptions(seed=0, schedule=("expected",))
    )
    assert "expected" in run.actions
    again = sherlock(
        features, objective, ["min", "min"], 20, SherlockOptions(seed=0, schedule=("expected",))
    )
    assert again.indices == run.indices
    with pytest.raises(ValueError, match="unknown schedule step.*exploitt"):
        sherlock(
            features,
            objective,
            ["min", "min"],
            20,
            SherlockOptions(schedule=("exploitt", "spread")),
        )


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


@pytest.mark.slow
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
        SherlockOptions(seed=0, initial=3, surrogate=surrogate, transform=transform),
    )
    assert len(set(run.indices)) == 12 and run.actions[:3] == ["initial"] * 3


@pytest.mark.slow
def test_sherlock_stops_when_the_front_stops_improving(table_flat, tmp_path):
    summary = table_flat(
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
