"""``object_size=auto``: the objects' size estimated from the frames, without ground truth."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest

from spot_framework.bench import run_cell
from spot_framework.datasets import open_dataset
from spot_framework.datasets.size import (
    ESTIMATED,
    ObjectSizeEstimateWarning,
    estimate_size,
    weighted_median,
)
from spot_framework.methods import load_method


@pytest.mark.parametrize(("side", "size"), [(6, 128), (12, 256)])
def test_a_scene_of_known_size_is_found_within_a_quarter(side: int, size: int) -> None:
    spec = f"synthetic-squares:side={side},size={size},frames=80,squares=4,object_size=auto"
    (sequence,) = open_dataset(spec).sequences()
    assert sequence.object_size is not None
    assert abs(sequence.object_size - side) <= 0.25 * side
    assert sequence.object_size_source == ESTIMATED


def test_a_video_without_movers_has_no_size_and_says_so() -> None:
    (sequence,) = open_dataset(
        "synthetic-squares:speed=0,frames=60,object_size=auto,seed=3"
    ).sequences()
    with pytest.warns(ObjectSizeEstimateWarning, match="too few for a size"):
        assert sequence.object_size is None
    assert sequence.object_size_source is None


def test_the_estimate_reads_no_ground_truth() -> None:
    (sequence,) = open_dataset("synthetic-squares:side=8,frames=60").sequences()
    found = estimate_size(frame.image for frame in sequence.frames())

    class Blind:
        """The same frames, and a ground truth that cannot be read."""

        def frames(self):  # type: ignore[no-untyped-def]
            return sequence.frames()

        @property
        def ground_truth(self):  # type: ignore[no-untyped-def]
            raise AssertionError("the estimate read the ground truth")

    assert estimate_size(frame.image for frame in Blind().frames()) == found


def test_the_weighted_median_is_the_median_of_the_repeated_values() -> None:
    rng = np.random.default_rng(0)
    values = rng.uniform(1, 50, 41)
    weights = rng.integers(1, 6, 41).astype(float)
    repeated = np.sort(np.repeat(values, weights.astype(int)))
    # the lower median of the values each repeated its weight's times
    assert weighted_median(values, weights) == repeated[(len(repeated) - 1) // 2]
    assert weighted_median(values, np.ones(41)) == float(np.median(values))


def test_the_row_says_the_size_was_estimated_and_the_methods_follow_it() -> None:
    spec = "synthetic-squares:side=12,size=160,frames=40,squares=3,object_size=auto"
    (sequence,) = open_dataset(spec).sequences()
    result = run_cell(load_method("mog2"), sequence, dataset=spec)
    assert result.scaled is not None
    assert result.scaled["source"] == ESTIMATED
    assert result.scaled["object_size"] == pytest.approx(12, rel=0.25)
    # mog2's smallest blob is an area for 6 px objects (4 px^2): x (12 / 6)^2
    assert result.scaled["values"]["regions.min_area"] == round(
        4 * (result.scaled["object_size"] / 6) ** 2
    )


def test_auto_replaces_the_kinds_default_and_is_its_own_cell() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no default-size announcement under auto
        (declared,) = open_dataset("synthetic-squares:side=9,frames=30").sequences()
        (auto,) = open_dataset("synthetic-squares:side=9,frames=30,object_size=AUTO").sequences()
    assert declared.object_size_source == "the squares' side"
    assert auto.object_size_source == ESTIMATED
    assert auto.name == declared.name and auto.num_frames == declared.num_frames


def test_an_estimated_sequence_survives_pickling() -> None:
    (sequence,) = open_dataset("synthetic-squares:frames=30,object_size=auto").sequences()
    copy = pickle.loads(pickle.dumps(sequence))
    assert copy.name == sequence.name
    assert copy.object_size == sequence.object_size


def test_a_kind_that_declares_no_size_estimates_it_unless_told_none(tmp_path) -> None:
    from spot_framework.datasets.stats import export_viso

    (scene,) = open_dataset("synthetic-squares:side=10,size=160,frames=60,squares=4").sequences()
    export_viso(scene, tmp_path / "clip", quality=95)
    (plain,) = open_dataset(f"mot:{tmp_path / 'clip'}").sequences()
    assert plain.object_size_source == ESTIMATED
    assert plain.object_size == pytest.approx(10, rel=0.25)
    (none,) = open_dataset(f"mot:{tmp_path / 'clip'}:object_size=0").sequences()
    assert none.object_size is None and none.object_size_source is None
    (given,) = open_dataset(f"mot:{tmp_path / 'clip'}:object_size=30").sequences()
    assert (given.object_size, given.object_size_source) == (30, "given")
    # a kind's own size stands where none is given (the squares' side here)
    (declared,) = open_dataset("synthetic-squares:side=9,frames=30").sequences()
    assert (declared.object_size, declared.object_size_source) == (9, "the squares' side")


def test_a_window_keeps_the_whole_videos_estimate() -> None:
    spec = "synthetic-squares:side=10,size=160,frames=60,squares=4,object_size=auto"
    (whole,) = open_dataset(spec).sequences()
    (cut,) = open_dataset(spec + ",window=5,lead=0").sequences()
    assert cut.num_frames == 5  # five frames alone hold too few blobs for a size
    assert cut.object_size == whole.object_size == pytest.approx(10, rel=0.25)
    assert cut.object_size_source == ESTIMATED
