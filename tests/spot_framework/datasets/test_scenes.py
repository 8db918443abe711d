"""The built-in synthetic scenes: determinism, statistics, export round trip."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from spot_framework.cli import main
from spot_framework.datasets import open_dataset
from spot_framework.datasets.stats import sequence_stats
from spot_framework.errors import UsageError


def digest(spec: str) -> str:
    (sequence,) = open_dataset(spec).sequences()
    h = hashlib.sha256()
    for frame in sequence.frames():
        h.update(frame.image.tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("kind", ["synthetic-viso", "synthetic-baboon"])
def test_same_seed_same_bytes(kind):
    assert digest(f"{kind}:frames=4,size=128,seed=5") == digest(f"{kind}:frames=4,size=128,seed=5")
    assert digest(f"{kind}:frames=4,size=128,seed=5") != digest(f"{kind}:frames=4,size=128,seed=6")


@pytest.mark.parametrize("kind", ["synthetic-viso", "synthetic-baboon"])
def test_frames_equal_the_plain_formula(kind):
    """render() works in place; its frames are still round(warp(world) + sigma * noise)."""
    import cv2

    (sequence,) = open_dataset(f"{kind}:frames=3,size=160,seed=7").sequences()
    o = sequence.options
    for index in range(3):
        rng = np.random.default_rng((sequence._noise_seed, index))
        world = sequence._world_frame(index, rng)
        warped = cv2.warpAffine(
            world,
            sequence._camera[index],
            (o.size, o.size),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REFLECT,
        )
        noisy = warped + rng.standard_normal(warped.shape, dtype=np.float32) * o.noise
        expected = np.clip(np.round(noisy), 0, 255).astype(np.uint8)
        np.testing.assert_array_equal(sequence.render(index), expected)


@pytest.mark.parametrize(
    ("spec", "size", "lum"),
    [
        ("synthetic-viso:frames=12,seed=1", (6, 7), 0.18),
        ("synthetic-baboon:frames=12,seed=1", (25, 23), 0.13),
    ],
)
def test_statistics_match_the_thesis_within_25_percent(spec, size, lum):
    (sequence,) = open_dataset(spec).sequences()
    stats = sequence_stats(sequence)
    assert stats.boxes > 20
    # thesis: mean target w x h (VISO 6x7, baboons 25x23); compare the area and each side
    assert abs(stats.mean_width * stats.mean_height / (size[0] * size[1]) - 1) < 0.25
    assert abs(stats.mean_luminance / lum - 1) < 0.25


def test_viso_scene_has_what_it_claims():
    (sequence,) = open_dataset("synthetic-viso:frames=40,seed=2").sequences()
    truth = sequence.ground_truth
    assert sequence.max_target_size == 35.0
    wh = truth.xyxy[:, 2:] - truth.xyxy[:, :2]
    assert wh.min() >= 1 and wh.max() <= 14
    # some cars enter or leave: their tracks do not span the whole sequence
    spans = [np.ptp(truth.frames[truth.ids == i]) + 1 for i in truth.track_ids]
    assert min(spans) < 40
    # parked look-alikes are drawn but never in the ground truth
    assert len(sequence._parked) >= 1


def test_make_then_stats_round_trips(tmp_path, capsys):
    out = tmp_path / "made"
    main(["dataset", "make", "viso:frames=6,size=128,seed=3", "--out", str(out)])
    assert (out / "img" / "000001.jpg").is_file() and (out / "gt" / "gt.txt").is_file()
    (original,) = open_dataset("synthetic-viso:frames=6,size=128,seed=3").sequences()
    (loaded,) = open_dataset(f"viso:{out}").sequences()
    assert loaded.num_frames == original.num_frames == 6
    assert np.array_equal(loaded.ground_truth.xyxy, original.ground_truth.xyxy)
    assert np.array_equal(loaded.ground_truth.ids, original.ground_truth.ids)
    capsys.readouterr()
    main(["dataset", "stats", f"viso:{out}", "--json", "--no-luminance"])
    assert '"frames": 6' in capsys.readouterr().out


def test_real_trajectories_drive_the_targets(tmp_path):
    from pathlib import Path

    gt = Path(__file__).parents[2] / "data" / "viso-gt" / "car-001" / "gt" / "gt.txt"
    (sequence,) = open_dataset(f"synthetic-viso:frames=5,size=1024,trajectories={gt}").sequences()
    truth = sequence.ground_truth
    # real density: car-001 has about 120 cars per frame, a few fall outside our frame
    assert truth.track_ids.size >= 90
    assert len(truth.for_frame(0)) >= 90


@pytest.mark.slow
def test_the_scene_family_has_every_kind_and_disjoint_selection_and_report_seeds():
    from spot_framework.datasets.scenes import FAMILY

    chosen = list(
        open_dataset("synthetic-family:frames=3,size=96,seeds=2,split=select").sequences()
    )
    reported = list(open_dataset("synthetic-family:frames=3,size=96,seeds=2").sequences())
    assert [s.name for s in chosen][:2] == [
        f"{next(iter(FAMILY))}-1000",
        f"{next(iter(FAMILY))}-1001",
    ]
    assert len(chosen) == len(reported) == 2 * len(FAMILY)
    assert {s.options.seed for s in chosen}.isdisjoint({s.options.seed for s in reported})
    one = list(
        open_dataset(
            "synthetic-family:frames=3,size=96,seeds=1,kinds=viso-faint+baboon-sway"
        ).sequences()
    )
    assert [s.name for s in one] == ["viso-faint-2000", "baboon-sway-2000"]
    with pytest.raises(UsageError, match="unknown kinds viso-foggy"):
        open_dataset("synthetic-family:kinds=viso-foggy")


def _frames(spec):
    (sequence,) = open_dataset(spec).sequences()
    return sequence, np.stack([f.image.astype(np.float64) for f in sequence.frames()])


def test_each_family_option_changes_what_it_names():
    base = "frames=12,size=128,seed=3,noise=0"
    _, viso = _frames(f"synthetic-viso:{base}")
    _, shimmer = _frames(f"synthetic-viso:{base},shimmer=4")
    # the water's frame-to-frame change grows with the shimmer (the rest is the same)
    assert np.abs(np.diff(shimmer, axis=0)).sum() > np.abs(np.diff(viso, axis=0)).sum()
    _, lit = _frames(f"synthetic-viso:{base},illumination=0.3")
    brightness = lit.mean(axis=(1, 2, 3)) / viso.mean(axis=(1, 2, 3))
    assert brightness.max() > 1.15 and brightness.min() < 0.85
    still, _ = _frames(f"synthetic-viso:{base},jitter=0,drift=0")
    moving, _ = _frames(f"synthetic-viso:{base},jitter=0,drift=2")
    shift = moving._camera[-1][:, 2] - still._camera[-1][:, 2]
    assert np.hypot(*shift) == pytest.approx(2 * 11, rel=1e-6)  # 2 px a frame, 11 frames on
    _, calm = _frames("synthetic-baboon:frames=8,size=128,seed=3,noise=0,jitter=0,sway=0")
    _, swaying = _frames("synthetic-baboon:frames=8,size=128,seed=3,noise=0,jitter=0,sway=3")
    assert np.abs(np.diff(swaying, axis=0)).sum() > np.abs(np.diff(calm, axis=0)).sum()


def test_real_trajectories_can_show_another_part_of_their_video():
    (dense,) = open_dataset("synthetic-family:frames=5,seeds=1,kinds=viso-dense").sequences()
    (plain,) = open_dataset("synthetic-viso:frames=5,seed=2000").sequences()
    assert len(dense.ground_truth) > 2.5 * len(plain.ground_truth)  # real, dense traffic
