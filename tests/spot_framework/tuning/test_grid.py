"""Tuning: the shared-work grid scores as one-by-one runs do."""

from __future__ import annotations

from unittest import mock

import pytest

from spot_framework.bench import run_cell
from spot_framework.datasets import open_dataset
from spot_framework.methods import load_method, space_grid
from spot_framework.tuning.grid import build_tree, count_nodes, evaluate_shared
from spot_stages.particle_filter import ParticleFilter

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
        assert (counts.tp, counts.fp, counts.fn) == (
            alone.scores["tp"],
            alone.scores["fp"],
            alone.scores["fn"],
        ), config


def test_the_tree_shares_upstream_stages():
    method = load_method("spot").with_space("thesis")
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


@pytest.mark.slow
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
        assert (counts.tp, counts.fp, counts.fn) == (
            alone.scores["tp"],
            alone.scores["fp"],
            alone.scores["fn"],
        ), config
