"""The compiled forms of DBSCAN's noise test give the NumPy references' pixels."""

from __future__ import annotations

import numpy as np
import pytest

from spot_stages import compiled
from spot_stages.dbscan import (
    Dbscan,
    DbscanConfig,
    dbscan_survivors_sklearn,
    marked_is_cheaper,
    marked_neighbour_counts,
    neighbour_counts,
    survivors_from_counts,
    survivors_from_marked,
)


def test_numba_is_there_so_the_compiled_forms_are_what_runs():
    # a dependency: without it the stages fall back to the NumPy forms (tested below)
    assert compiled.AVAILABLE and Dbscan.compiled


@pytest.mark.parametrize("eps", [0.5, 1.0, 1.5, 2.5, 4.5, 6.0, 9.5])
@pytest.mark.parametrize("density", [0.0, 0.02, 0.3])
def test_the_marked_pixels_counts_and_survivors_are_the_grids(eps, density):
    rng = np.random.default_rng(int(eps * 10) + int(density * 100))
    mask = rng.random((61, 83)) < density
    mask[:3, :3] = density > 0  # a corner cluster: the frame's edges are counted too
    marked = marked_neighbour_counts(mask, eps)
    dense = neighbour_counts(mask, eps)
    assert np.array_equal(marked.counts, dense[marked.rows, marked.cols])
    assert np.array_equal(np.flatnonzero(mask), marked.rows * mask.shape[1] + marked.cols)
    for min_samples in (1, 3, 9, 40):
        expected = survivors_from_counts(mask, dense, eps, min_samples)
        assert np.array_equal(survivors_from_marked(mask, marked, eps, min_samples), expected)


def test_the_marked_survivors_are_scikit_learns():
    rng = np.random.default_rng(5)
    mask = rng.random((40, 50)) < 0.08
    marked = marked_neighbour_counts(mask, 2.5)
    assert np.array_equal(
        survivors_from_marked(mask, marked, 2.5, 4), dbscan_survivors_sklearn(mask, 2.5, 4)
    )


@pytest.mark.parametrize("fill", ["none", "holes", "hull"])
def test_the_stage_gives_the_same_mask_compiled_or_not(monkeypatch, fill):
    rng = np.random.default_rng(11)
    mask = rng.random((90, 120)) < 0.03
    mask[30:40, 50:62] = True  # an object among the specks
    config = DbscanConfig(eps=3.0, m=8, ko=5, fill=fill)
    compiled_mask = Dbscan(config).denoise(mask)
    monkeypatch.setattr(Dbscan, "compiled", False)
    reference = Dbscan(config).denoise(mask)
    assert compiled_mask[30:40, 50:62].all()
    assert np.array_equal(compiled_mask, reference)


def test_a_dense_mask_is_counted_on_the_grid_and_a_sparse_one_at_its_pixels():
    sparse = np.zeros((200, 200), bool)
    sparse[::20, ::20] = True  # a quarter percent of the frame
    assert marked_is_cheaper(sparse, 6.0)
    assert not marked_is_cheaper(np.ones((200, 200), bool), 6.0)
    assert not marked_is_cheaper(np.random.default_rng(0).random((200, 200)) < 0.05, 6.0)
