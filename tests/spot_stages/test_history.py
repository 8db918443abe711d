"""Spot's history background on synthetic scenes with known answers."""

from __future__ import annotations

import cv2
import numpy as np

from spot_framework.types import Motion
from spot_stages import history
from spot_stages.history import History, HistoryConfig


def run(stage, frames, motions=None):
    out = []
    for index, frame in enumerate(frames):
        motion = motions[index] if motions else Motion.empty()
        out.append(stage.apply(frame, motion))
    return out


def test_warm_up_outputs_nothing(texture):
    stage = History(HistoryConfig(h=4))
    results = run(stage, [texture] * 4)
    assert [r.ready for r in results] == [False, False, False, True]
    assert not results[-1].mask.any()  # a still scene has no motion


def test_low_contrast_blob_is_flagged_and_shimmer_is_not(texture):
    rng = np.random.default_rng(3)
    frames = []
    for t in range(14):
        frame = texture.astype(np.int16)
        x = 40 + 2 * t
        frame[100:108, x : x + 8] += 15  # a low-contrast blob, 2 px per frame
        # shimmer: a patch re-randomised every frame, bright and dark frames in turn so
        # that every pixel changes in every pair (what Algorithm 4.6.1 removes)
        band = (150, 230) if t % 2 else (20, 100)
        frame[20:60, 180:240] = rng.integers(*band, (40, 60))
        frames.append(np.clip(frame, 0, 255).astype(np.uint8))
    frames = [cv2.blur(f, (3, 3)) for f in frames]
    stage = History(HistoryConfig(h=6, s=48))
    results = run(stage, frames)
    final = results[-1].mask
    x = 40 + 2 * 13
    near_blob = final[96:112, x - 12 : x + 12]
    assert near_blob.sum() >= 10
    shimmer = final[22:58, 182:238]
    assert shimmer.mean() < 0.02
    elsewhere = final.copy()
    elsewhere[96:112, x - 14 : x + 12] = False
    assert elsewhere.sum() < 60


def test_borders_uncovered_by_a_camera_shift_are_not_flagged(texture):
    # the camera pans 2 px per frame; registration is exact (given)
    big = np.pad(texture, 40, mode="reflect")
    frames, motions = [], []
    for t in range(8):
        frames.append(np.ascontiguousarray(big[40 : 40 + 256, 40 + 2 * t : 40 + 2 * t + 256]))
        lags = np.array([[[1, 0, -2.0 * k], [0, 1, 0], [0, 0, 1]] for k in range(1, 6)])
        motions.append(Motion(lags, np.ones(5, bool)))
    results = run(History(HistoryConfig(h=6, s=48)), frames, motions)
    last = results[-1]
    # the oldest frame was 10 px to the left: its right edge gives no data there
    assert not last.valid[:, -10:].any()
    assert last.valid[:, :-12].all()
    assert not last.mask[:, -12:].any()
    assert last.mask.mean() < 0.01


def test_intermittent_shimmer_is_not_removed(texture):
    """A documented limit: pseudo-motion that rests in some pairs has medium weights."""
    rng = np.random.default_rng(4)
    frames = []
    for _ in range(8):
        frame = texture.copy()
        frame[20:60, 180:240] = rng.integers(60, 200, (40, 60))
        frames.append(cv2.blur(frame, (3, 3)))
    final = run(History(HistoryConfig(h=6, s=48)), frames)[-1].mask
    assert final[22:58, 182:238].mean() > 0.3


def test_literal_weights_are_an_option(texture):
    frames = [texture] * 6
    literal = run(History(HistoryConfig(h=6, weights="stable")), frames)[-1]
    # counting stable pairs makes a still scene "pseudo-motion everywhere": all zeroed
    assert literal.ready and not literal.mask.any()


def _plain(window, s, weights):
    """Algorithms 4.2-4.7 written plainly (float mean change, boolean masks)."""
    table = np.floor(np.arange(256) * s / 255.0).astype(np.uint8)
    q = [table[f] for f in window]
    pairs = len(window) - 1
    changes = np.zeros(window[0].shape, np.int64)
    dissimilarity = np.zeros(window[0].shape, np.int64)
    background = np.zeros(window[0].shape, np.int64)
    has_value = np.zeros(window[0].shape, bool)
    for i in range(pairs, 0, -1):
        changed = np.abs(q[i].astype(int) - q[i - 1]) > 1
        changes += changed
        dissimilarity += np.where(changed, np.abs(window[i].astype(int) - window[i - 1]), 0)
        fill = ~changed & ~has_value
        background[fill] = window[i - 1][fill]
        has_value |= fill
    w = changes if weights == "changes" else pairs - changes
    mean = dissimilarity / pairs
    subtracted = np.abs(window[-1].astype(int) - background)
    subtracted[(w >= pairs) | ~has_value] = 0

    def level(v):
        return 1 + (v > np.floor(255 / 3)) + (v >= np.floor(2 * 255 / 3))

    a, d = level(subtracted), level(mean)
    third = pairs // 3
    return (((w > third) & (w < pairs)) & (a >= d)) | ((w <= third) & (a > d))


def test_the_stage_equals_the_plain_algorithm_on_random_windows():
    rng = np.random.default_rng(3)
    for h, s, weights in (
        (3, 10, "changes"),
        (6, 40, "changes"),
        (8, 255, "stable"),
        (9, 2, "changes"),
    ):
        stage = History(HistoryConfig(h=h, s=s, weights=weights))
        # coarse noise plus a few saturated blocks: every level and weight occurs
        frames = [rng.integers(0, 256, (24, 32), dtype=np.uint8) for _ in range(h + 2)]
        for f in frames[::2]:
            f[4:12, 4:12] = 255
        results = run(stage, frames)
        for t in range(h - 1, len(frames)):
            expected = _plain(frames[t - h + 1 : t + 1], s, weights)
            np.testing.assert_array_equal(results[t].mask, expected)


def test_the_rule_run_band_by_band_equals_the_plain_algorithm(monkeypatch):
    # bands of three rows of a 32 px frame, the last one short: the per-pixel rule is cut
    # into eight bands, and must not see it
    monkeypatch.setattr(history, "_BAND_PIXELS", 3 * 32)
    rng = np.random.default_rng(4)
    stage = History(HistoryConfig(h=5, s=20))
    frames = [rng.integers(0, 256, (23, 32), dtype=np.uint8) for _ in range(8)]
    for f in frames[::2]:
        f[4:12, 4:12] = 255
    results = run(stage, frames)
    for t in range(4, len(frames)):
        np.testing.assert_array_equal(results[t].mask, _plain(frames[t - 4 : t + 1], 20, "changes"))


def _source_coordinates(homography, height, width):
    """Where warpPerspective samples each pixel of its output (float64, no rounding)."""
    inverse = np.linalg.inv(homography)
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float64)
    w = inverse[2, 0] * xs + inverse[2, 1] * ys + inverse[2, 2]
    x = (inverse[0, 0] * xs + inverse[0, 1] * ys + inverse[0, 2]) / w
    y = (inverse[1, 0] * xs + inverse[1, 1] * ys + inverse[1, 2]) / w
    return x, y


def test_coverage_from_the_border_strips_is_the_warp_of_ones():
    rng = np.random.default_rng(5)
    height, width = 90, 120
    ones = np.ones((height, width), np.uint8)
    cases = []
    for _ in range(150):  # small camera motions: shifts, rotation and scale, perspective
        homography = np.eye(3)
        homography[:2, 2] = rng.normal(0, 2.5, 2)
        homography[:2, :2] += rng.normal(0, 2e-3, (2, 2))
        homography[2, :2] = rng.normal(0, 2e-5, 2)
        cases.append(homography)
    shift = np.eye(3)
    shift[:2, 2] = (40.0, -35.0)  # beyond a quarter of the frame: the whole-frame warp
    cases.append(shift)
    ties = 0
    for homography in cases:
        expected = cv2.warpPerspective(ones, homography, (width, height), flags=cv2.INTER_NEAREST)
        covered = history._covered(homography, height, width)
        assert covered.dtype == bool and covered.shape == (height, width)
        differ = covered != expected.astype(bool)
        if differ.any():
            # only where the sampled point lies on a rounding tie at the frame's edge,
            # which floating point may round either way
            x, y = _source_coordinates(homography, height, width)
            edge = np.minimum.reduce(
                [
                    np.abs(x + 0.5),
                    np.abs(x - width + 0.5),
                    np.abs(y + 0.5),
                    np.abs(y - height + 0.5),
                ]
            )
            assert edge[differ].max() < 1e-6
            ties += int(differ.sum())
    assert ties <= 5  # a handful of ties in 151 warps, not a systematic difference


def test_validity_anded_on_the_strips_is_the_and_of_the_whole_masks():
    rng = np.random.default_rng(8)
    height, width = 90, 120
    for _ in range(20):  # a window's worth of motions at a time, one large now and then
        motions = []
        for _ in range(7):
            homography = np.eye(3)
            homography[:2, 2] = rng.normal(0, 2.5 if rng.random() < 0.9 else 30.0, 2)
            homography[:2, :2] += rng.normal(0, 2e-3, (2, 2))
            homography[2, :2] = rng.normal(0, 2e-5, 2)
            motions.append(homography)
        expected = np.ones((height, width), bool)
        valid = np.ones((height, width), bool)
        for homography in motions:
            expected &= history._covered(homography, height, width)
            history._and_covered(valid, homography)
        assert np.array_equal(valid, expected)
        assert not valid.all()  # the strips did take pixels away


def test_masked_copy_is_numpys():
    rng = np.random.default_rng(6)
    for dtype in (np.uint8, np.float32):
        destination = rng.integers(0, 200, (17, 33)).astype(dtype)
        source = rng.integers(0, 200, (17, 33)).astype(dtype)
        where = rng.random((17, 33)) < 0.4
        expected = destination.copy()
        np.copyto(expected, source, where=where)
        history._copy_where(destination, source, where)
        np.testing.assert_array_equal(destination, expected)


def test_spot_at_the_largest_window_of_its_space_gets_every_lag_registered():
    # before: spot.toml kept 5 homographies while its [space] reached h = 8, and the
    # window's two oldest frames were taken as not moved
    from spot_framework.datasets import open_dataset
    from spot_framework.methods import load_method

    method = load_method("spot:background.h=8")
    pipeline = method.pipeline()
    registration = pipeline.stages["registration"]
    (sequence,) = open_dataset("synthetic-viso:frames=12,size=96,jitter=0.8").sequences()
    lengths = []
    for frame in sequence.frames():
        image = pipeline.stages["preprocessor"].preprocess(frame.image)
        lengths.append(len(registration.register(image)))
    assert max(lengths) >= 7


def test_noise_relative_levels_see_a_faint_blob_the_thesis_levels_miss(texture):
    # a blob of 12 grey levels on sensor noise of sigma 2, 2 px per frame, s = 32
    rng = np.random.default_rng(5)
    frames = []
    for t in range(12):
        frame = texture.astype(np.float64) + rng.normal(0, 2, texture.shape)
        x = 40 + 2 * t
        frame[100:110, x : x + 10] += 12
        frames.append(cv2.blur(np.clip(frame, 0, 255).astype(np.uint8), (3, 3)))
    x = 40 + 2 * 11
    found = {}
    for levels in ("thesis", "noise"):
        stage = History(HistoryConfig(h=6, s=32, levels=levels, level_k=3.0))
        mask = run(stage, frames)[-1].mask
        found[levels] = (int(mask[98:112, x - 4 : x + 12].sum()), int(mask.sum()))
    thesis, noise = found["thesis"], found["noise"]
    assert noise[0] >= 20 and noise[0] > 3 * max(thesis[0], 1)  # the blob is found
    assert noise[1] - noise[0] < 0.02 * texture.size  # and the noise is not


def _moving_blob(texture, *, contrast, width, speed, frames=12, seed=7):
    """A ``width`` px square blob of ``contrast`` grey levels moving ``speed`` px per
    frame to the right over the texture, with sensor noise of sigma 2, blurred as
    spot.blur_gray does; returns the frames and the blob's last column span."""
    rng = np.random.default_rng(seed)
    out = []
    for t in range(frames):
        frame = texture.astype(np.float64) + rng.normal(0, 2, texture.shape)
        x = 40 + speed * t
        frame[100 : 100 + width, x : x + width] += contrast
        out.append(cv2.blur(np.clip(frame, 0, 255).astype(np.uint8), (3, 3)))
    x = 40 + speed * (frames - 1)
    return out, (x, x + width)


def test_memory_gate_removes_the_trail_the_thesis_rule_leaves_behind_the_object(texture):
    # the thesis rule flags every pixel the blob covered and left within the window;
    # the gate keeps only pixels where the current frame differs from the background
    # remembered across frames, which has the scene from before the blob came
    frames, (x0, x1) = _moving_blob(texture, contrast=60, width=10, speed=3, frames=20)
    trail, on_object = {}, {}
    for name, options in {
        "thesis": {},
        "window": {"gate": 3.0},
        "memory": {"gate": 3.0, "gate_against": "memory"},
    }.items():
        mask = run(History(HistoryConfig(h=6, s=32, **options)), frames)[-1].mask
        trail[name] = int(mask[98:112, : x0 - 2].sum())  # behind the blob's current place
        on_object[name] = int(mask[100:110, x0:x1].sum())
    assert trail["thesis"] >= 40  # the defect: a trail of several blob widths
    assert trail["memory"] <= trail["thesis"] // 10
    assert on_object["memory"] >= on_object["thesis"] * 0.9  # what is on the object stays
    # the window's own background holds the blob where it overlaps its last place, so
    # gating against it cuts the trail but also half of the object
    assert on_object["window"] < on_object["thesis"] * 0.7


def test_grow_fills_the_inside_the_moving_rule_leaves_out(texture):
    frames, (x0, x1) = _moving_blob(texture, contrast=60, width=10, speed=3, frames=20)
    inside = {}
    for grow in (False, True):
        config = HistoryConfig(h=6, s=32, gate=3.0, gate_against="memory", grow=grow)
        mask = run(History(config), frames)[-1].mask
        inside[grow] = float(mask[100:110, x0:x1].mean())
        assert int(mask[98:112, : x0 - 2].sum()) <= 8  # and no trail either way
    assert inside[False] < 0.7
    assert inside[True] > 0.95


def test_memory_follows_the_camera_and_is_reset_between_sequences(texture):
    # a still scene seen by a camera panning 2 px a frame, registration given: the
    # remembered background moves with it, so nothing is flagged
    big = np.pad(texture, 40, mode="reflect")
    frames, motions = [], []
    for t in range(12):
        frames.append(np.ascontiguousarray(big[40 : 40 + 256, 40 + 2 * t : 40 + 2 * t + 256]))
        lags = np.array([[[1, 0, -2.0 * k], [0, 1, 0], [0, 0, 1]] for k in range(1, 6)])
        motions.append(Motion(lags, np.ones(5, bool)))
    stage = History(HistoryConfig(h=6, gate=2.0, gate_against="memory", grow=True))
    first = run(stage, frames, motions)
    assert sum(int(r.mask.sum()) for r in first) == 0
    stage.reset()
    assert stage._memory is None
    again = run(stage, frames, motions)
    assert [r.mask.sum() for r in again] == [r.mask.sum() for r in first]


def test_learnt_spread_silences_texture_that_registration_cannot_align(texture):
    # a textured scene jittering by up to 0.6 px a frame, the motion given exactly: the
    # interpolation leaves differences on fine texture that a global noise does not
    # cover; each pixel's own spread about the memory does, and the blob stays
    rng = np.random.default_rng(3)
    frames, motions, offsets = [], [], []
    for t in range(40):
        dx, dy = rng.uniform(-0.6, 0.6, 2)
        offsets.append((dx, dy))
        shift = np.float32([[1, 0, dx], [0, 1, dy]])
        frame = cv2.warpAffine(texture, shift, (256, 256), borderMode=cv2.BORDER_REFLECT)
        frame = frame.astype(np.float64) + rng.normal(0, 2, frame.shape)
        frame[100:110, 40 + 3 * t : 50 + 3 * t] += 60
        frames.append(cv2.blur(np.clip(frame, 0, 255).astype(np.uint8), (3, 3)))
        lags = [
            [[1, 0, dx - offsets[t - k][0]], [0, 1, dy - offsets[t - k][1]], [0, 0, 1]]
            if t >= k
            else np.eye(3)
            for k in range(1, 8)
        ]
        motions.append(Motion(np.array(lags, float), np.ones(7, bool)))
    x0 = 40 + 3 * 39
    found = {}
    for rate in (0.0, 0.05):
        config = HistoryConfig(h=6, s=32, gate=4.0, gate_against="memory", spread_rate=rate)
        mask = run(History(config), frames, motions)[-1].mask
        away = mask.copy()
        away[95:115] = False
        found[rate] = (float(mask[100:110, x0 : x0 + 10].mean()), int(away.sum()))
    assert found[0.0][1] >= 100  # the texture's clutter
    assert found[0.05][1] <= found[0.0][1] // 2
    assert found[0.05][0] >= 0.9 * found[0.0][0] > 0.3
