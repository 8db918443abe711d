"""Grid DBSCAN keeps exactly the pixels scikit-learn's DBSCAN does not call noise."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from spot_framework.stages import Step, stage_steps
from spot_stages.dbscan import (
    Dbscan,
    DbscanConfig,
    dbscan_survivors_grid,
    dbscan_survivors_sklearn,
    neighbour_counts,
)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    density=st.floats(0.02, 0.5),
    eps=st.sampled_from([0.5, 0.9, 1, 1.5, 2, 2.5, 3.5, 4.5, 9.5]),
    min_samples=st.integers(1, 20),
)
def test_grid_equals_sklearn(seed, density, eps, min_samples):
    rng = np.random.default_rng(seed)
    mask = rng.random((40, 48)) < density
    grid = dbscan_survivors_grid(mask, eps, min_samples)
    reference = dbscan_survivors_sklearn(mask, eps, min_samples)
    assert np.array_equal(grid, reference)


@pytest.mark.parametrize("eps", [0.5, 1, 1.5, 2.5, 3.5, 4.5, 6.2, 8.5, 9.5])
def test_neighbour_counts_are_the_brute_force_counts(eps):
    rng = np.random.default_rng(int(eps * 10))
    mask = rng.random((31, 37)) < 0.3
    mask[3:12, 5:20] = True  # a dense block: counts near the disc's size
    rows, cols = np.nonzero(mask)
    ys, xs = np.mgrid[0:31, 0:37]
    distance2 = (ys[..., None] - rows) ** 2 + (xs[..., None] - cols) ** 2
    expected = (distance2 <= eps * eps).sum(axis=-1)
    np.testing.assert_array_equal(neighbour_counts(mask, eps), expected)


@pytest.mark.parametrize(("height", "width"), [(1, 30), (4, 30), (30, 3), (2, 2)])
def test_a_frame_smaller_than_the_disc_equals_sklearn(height, width):
    rng = np.random.default_rng(height * 100 + width)
    mask = rng.random((height, width)) < 0.6
    for eps, min_samples in ((5, 3), (9.5, 4)):  # a disc wider than the frame
        grid = dbscan_survivors_grid(mask, eps, min_samples)  # was a broadcast error
        np.testing.assert_array_equal(grid, dbscan_survivors_sklearn(mask, eps, min_samples))


def test_blobs_survive_scattered_noise_does_not():
    mask = np.zeros((60, 60), bool)
    mask[10:16, 10:17] = True
    mask[[40, 5, 50], [5, 50, 45]] = True
    survivors = dbscan_survivors_grid(mask, 2.5, 9)
    assert survivors[10:16, 10:17].all()
    assert survivors.sum() == 42


def test_eps_below_one_warns_and_empties_unless_every_point_is_core():
    with pytest.warns(UserWarning, match="eps=0.5 < 1 px with m > 1"):
        config = DbscanConfig(eps=0.5, m=9)
    mask = np.ones((10, 10), bool)
    assert not Dbscan(config).denoise(mask).any()
    # m = 1: every point is a core point (scikit-learn keeps them all), and no warning
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        single = DbscanConfig(eps=0.5, m=1, ko=1)
    mask = np.zeros((10, 10), bool)
    mask[[2, 5, 7], [3, 5, 1]] = True
    assert np.array_equal(dbscan_survivors_grid(mask, 0.5, 1), mask)
    assert np.array_equal(dbscan_survivors_sklearn(mask, 0.5, 1), mask)
    assert np.array_equal(Dbscan(single).denoise(mask), mask)


def test_closing_joins_nearby_groups():
    mask = np.zeros((30, 30), bool)
    mask[10:16, 5:10] = True
    mask[10:16, 11:16] = True  # a one-pixel gap
    out = Dbscan(DbscanConfig(eps=1.5, m=3, ko=3)).denoise(mask)
    assert out[10:16, 10].all()


@pytest.mark.parametrize("backend", ["grid", "sklearn"])
@pytest.mark.parametrize(("eps", "m", "ko"), [(2.5, 9, 5), (1.5, 1, 1), (4.5, 15, 9)])
def test_steps_run_in_order_are_the_denoiser(backend, eps, m, ko):
    mask = np.random.default_rng(4).random((48, 64)) < 0.2
    stage = Dbscan(DbscanConfig(eps=eps, m=m, ko=ko, backend=backend))
    value: object = (mask,)
    for step in stage_steps(Dbscan):
        value = stage.step(step.name, value)
    assert np.array_equal(value, stage.denoise(mask))
    assert value.any() and not value.all()


def test_a_step_declaration_is_checked_against_the_config():
    class Wrong(Dbscan):
        steps = (Step("neighbours", ("eps", "radius")),)

    with pytest.raises(TypeError, match="radius"):
        stage_steps(Wrong)

    class Twice(Dbscan):
        steps = (Step("a", ("eps",)), Step("b", ("eps",)))

    with pytest.raises(TypeError, match="two steps"):
        stage_steps(Twice)


def test_fill_covers_each_region_to_its_outline_and_keeps_the_boxes():
    from spot_stages.contours import Contours
    from spot_stages.dbscan import Dbscan, DbscanConfig, fill_regions

    mask = np.zeros((40, 50), bool)
    mask[5:20, 5:20] = True
    mask[9:16, 9:16] = False  # a ring: its hole is inside the object
    mask[25:35, 30:45] = True
    mask[28:32, 44] = False  # a notch open to the outside stays open
    filled = fill_regions(mask.view(np.uint8)).view(bool)
    assert (filled >= mask).all()  # every pixel kept
    assert filled[9:16, 9:16].all() and not filled[28:32, 44].any()
    assert filled.sum() == 15 * 15 + 10 * 15 - 4
    boxes = Contours().extract(mask).xyxy
    denoiser = Dbscan(DbscanConfig(eps=1.5, m=1, ko=1, fill="holes"))
    assert np.array_equal(Contours().extract(denoiser.denoise(mask)).xyxy, boxes)
    assert np.array_equal(denoiser.denoise(mask), filled)


def test_a_hull_fill_covers_each_region_to_its_convex_hull():
    from spot_stages.dbscan import fill_regions

    mask = np.zeros((30, 30), np.uint8)
    mask[5:20, 5] = 1  # an L: its hull is the triangle between its arms
    mask[19, 5:20] = 1
    hull = fill_regions(mask, "hull")
    assert (hull >= mask).all() and hull[15, 8] == 1 and hull[6, 18] == 0
    assert fill_regions(mask, "holes").sum() == mask.sum()  # an L has no hole
