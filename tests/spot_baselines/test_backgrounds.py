"""Every background model: quiet on a static scene, alert to a moving blob; +reg variants."""

from __future__ import annotations

import numpy as np
import pytest

from spot_framework import create_stage, load_method
from spot_framework.types import Motion

MODELS = {
    "baseline.frame_difference": {},
    "opencv.mog2": {"warm_up": 5},
    "opencv.knn": {"warm_up": 5},
    "baseline.vibe": {"warm_up": 1},
    "baseline.sigma_delta": {"warm_up": 5},
}


def scene(texture, frames, *, blob=True, noise_seed=0):
    rng = np.random.default_rng(noise_seed)
    out = []
    for t in range(frames):
        image = texture[:160, :160].astype(np.float32)
        image += rng.normal(0, 1.5, image.shape)
        if blob and t >= frames - 6:
            x = 30 + 4 * t - 4 * (frames - 6)
            image[70:82, x : x + 12] += 60
        out.append(np.clip(image, 0, 255).astype(np.uint8))
    return out


@pytest.mark.parametrize("name", list(MODELS))
def test_static_scene_is_quiet_and_a_moving_blob_is_flagged(big_texture, name):
    stage = create_stage("background", name, **MODELS[name])
    masks = [stage.apply(frame, Motion()) for frame in scene(big_texture, 30, blob=False)]
    static = masks[-1]
    assert static.ready
    assert static.mask.mean() < 0.01
    stage.reset()
    frames = scene(big_texture, 30)
    results = [stage.apply(frame, Motion()) for frame in frames]
    last = results[-1].mask
    x = 30 + 4 * 5
    assert last[70:82, x : x + 12].mean() > 0.3
    outside = last.copy()
    outside[64:88, x - 16 : x + 20] = False
    assert outside.mean() < 0.01


def panning(texture, frames, step):
    images, motions = [], []
    for t in range(frames):
        x = int(round(step * t))
        images.append(np.ascontiguousarray(texture[20:180, x : x + 160]))
        # content moves left by `step` px per frame: x_now = x_then - step
        h = np.array([[[1, 0, -float(step)], [0, 1, 0], [0, 0, 1]]])
        motions.append(Motion(h, np.array([True])))
    return images, motions


@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("step", [1, 3])
def test_compensated_models_are_quiet_on_a_pan_and_plain_ones_are_not(big_texture, name, step):
    images, motions = panning(big_texture, 20, step)
    plain = create_stage("background", name, **MODELS[name])
    compensated = create_stage("background", name, compensate=True, **MODELS[name])
    plain_masks = [plain.apply(i, m).mask for i, m in zip(images, motions, strict=True)]
    comp = [compensated.apply(i, m) for i, m in zip(images, motions, strict=True)]
    assert comp[-1].ready
    assert comp[-1].mask.mean() < 0.01
    assert np.mean([m.mean() for m in plain_masks[-5:]]) > 5 * max(
        np.mean([c.mask.mean() for c in comp[-5:]]), 0.001
    )


@pytest.mark.parametrize(
    "name", ["mog2+reg", "knn+reg", "vibe+reg", "sigma-delta+reg", "fd+reg", "spot-plus"]
)
def test_reg_methods_use_the_drift_free_registration(name):
    method = load_method(name)
    registration = method.stage("registration")
    assert registration.entry.name == "generic.flow"
    assert registration.config.mode == "keyframe"
    if name != "spot-plus":
        assert method.stage("background").config.compensate


def test_vibe_same_seed_same_masks(big_texture):
    frames = scene(big_texture, 12)
    a = create_stage("background", "baseline.vibe", seed=4)
    b = create_stage("background", "baseline.vibe", seed=4)
    for frame in frames:
        assert np.array_equal(a.apply(frame, Motion()).mask, b.apply(frame, Motion()).mask)


def test_vibe_absorbs_a_stopped_object_at_a_rate_set_by_subsampling(big_texture):
    def absorbed(subsampling):
        stage = create_stage("background", "baseline.vibe", subsampling=subsampling, seed=1)
        rng = np.random.default_rng(2)
        base = big_texture[:160, :160].astype(np.float32)

        def noisy(image):
            return np.clip(image + rng.normal(0, 3, image.shape), 0, 255).astype(np.uint8)

        for _ in range(5):
            stage.apply(noisy(base), Motion())
        parked = base.copy()
        parked[60:100, 60:100] += 35  # an object arrives and stays, beyond R = 20
        fractions = []
        for _ in range(150):
            fractions.append(stage.apply(noisy(parked), Motion()).mask[60:100, 60:100].mean())
        return np.array(fractions)

    fast, slow = absorbed(4), absorbed(16)
    assert fast[0] > 0.3 and slow[0] > 0.3  # flagged at first (the texture matches in parts)
    # pixels that match now and then take the object's values into their models and
    # pass them to their neighbours: the flagged fraction goes down over time ...
    assert fast[-10:].mean() < 0.5 * fast[:10].mean()
    assert slow[-10:].mean() < slow[:10].mean()
    # ... and faster with a smaller subsampling factor
    assert fast[40:60].mean() < slow[40:60].mean()


def shift(dx: float) -> Motion:
    return Motion(np.array([[[1, 0, dx], [0, 1, 0], [0, 0, 1]]]), np.array([True]))


@pytest.mark.parametrize("name", list(MODELS))
def test_a_still_camera_gives_the_plain_models_masks_exactly(big_texture, name):
    # the registration's noise on a still camera: steps of a few hundredths of a pixel
    frames = scene(big_texture, 24)
    noise = np.random.default_rng(1).normal(0, 0.03, len(frames))
    plain = create_stage("background", name, **MODELS[name])
    compensated = create_stage("background", name, compensate=True, **MODELS[name])
    for frame, dx in zip(frames, noise, strict=True):
        a = plain.apply(frame, Motion())
        b = compensated.apply(frame, shift(float(dx)))
        assert np.array_equal(a.mask, b.mask)
        assert np.array_equal(a.valid, b.valid)


def test_once_the_camera_has_moved_every_frame_is_warped(big_texture):
    frames = scene(big_texture, 8, blob=False)
    stage = create_stage("background", "opencv.mog2", compensate=True, warm_up=0)
    steps = [0.0, 0.3, 0.3, -0.6, 0.0, 0.0, 0.0, 0.0]  # 0.6 px from the reference at frame 2
    moving = []
    for frame, dx in zip(frames, steps, strict=True):
        stage.apply(frame, shift(dx))
        moving.append(stage._stabiliser.moving)
    assert moving == [False, False, True, True, True, True, True, True]
    still = create_stage("background", "opencv.mog2", compensate=True, still_below=1.0)
    for frame, dx in zip(frames, steps, strict=True):
        still.apply(frame, shift(dx))
    assert not still._stabiliser.moving  # 0.6 px never reached 1 px


def test_frame_difference_does_not_interpolate_a_still_frame(big_texture):
    frames = scene(big_texture, 6)
    plain = create_stage("background", "baseline.frame_difference")
    compensated = create_stage("background", "baseline.frame_difference", compensate=True)
    for frame in frames:
        a = plain.apply(frame, Motion())
        b = compensated.apply(frame, shift(0.2))
    assert np.array_equal(a.mask, b.mask)
    moved = create_stage("background", "baseline.frame_difference", compensate=True)
    for frame in frames:
        c = moved.apply(frame, shift(0.7))
    assert not np.array_equal(a.mask, c.mask)
