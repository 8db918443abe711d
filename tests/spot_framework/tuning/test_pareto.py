"""Tuning: Pareto masks, hypervolumes, ADRS and distances against their definitions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from spot_framework.tuning import references as references_module
from spot_framework.tuning.pareto import (
    adrs,
    expected_hypervolume_gains_2d,
    hypervolume_2d,
    hypervolume_gains,
    hypervolume_gains_2d,
    pareto_mask,
    reference_distances,
)

TABLE = Path(__file__).parents[3] / "benchmarks" / "data" / "slambench_orbslam2.csv"


PARTIAL_GRID = "ignore:--strategy grid with a budget"


# the tests cut grids short to stay small; the warning that says so is tested below
pytestmark = pytest.mark.filterwarnings(PARTIAL_GRID)


def _dominance_by_definition(points):
    keep = np.ones(len(points), bool)
    for i, point in enumerate(points):
        keep[i] = not (np.all(points <= point, axis=1) & np.any(points < point, axis=1)).any()
    return keep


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


def test_distance_to_front():
    front = np.array([[0.8, 0.4], [0.5, 0.9]])
    points = np.array([[0.8, 0.4], [0.4, 0.9], [0.9, 0.9], [0.4, 0.2]])
    got = references_module.distance_to_front(points, front, ["max", "max"])
    # on the front; 20 % short of (0.5, 0.9); beyond it;
    # (0.4, 0.2): 50 % short of (0.8, 0.4), 78 % of (0.5, 0.9)
    assert np.allclose(got, [0.0, 0.2, 0.0, 0.5])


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
