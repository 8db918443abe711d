"""``generic.flow`` recovers known warps; keyframe mode does not drift on a still camera;
the bookkeeping's modes compose and fall back as documented."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from spot_framework.datasets.scenes import VISO, SceneOptions, SceneSequence
from spot_framework.datasets.synthetic import SquaresOptions, SquaresSequence, textured_background
from spot_framework.generic.flow import Flow, FlowConfig
from spot_framework.generic.registration import MotionHistory, overlap


def corner_error(estimated: np.ndarray, true: np.ndarray, width: int, height: int) -> float:
    corners = np.array([[0, 0, 1], [width, 0, 1], [width, height, 1], [0, height, 1]], float)
    a, b = corners @ estimated.T, corners @ true.T
    return float(np.linalg.norm(a[:, :2] / a[:, 2:] - b[:, :2] / b[:, 2:], axis=1).mean())


@pytest.fixture(scope="module")
def texture() -> np.ndarray:
    rng = np.random.default_rng(3)
    return np.clip(textured_background(256, 256, rng=rng, scale=3.0), 0, 255).astype(np.uint8)


def rotation(degrees: float, size: int) -> np.ndarray:
    return np.vstack([cv2.getRotationMatrix2D((size / 2, size / 2), degrees, 1.0), [0, 0, 1]])


WARPS = {
    "translation": np.array([[1, 0, 3.5], [0, 1, -2.25], [0, 0, 1]]),
    "rotation": rotation(1.5, 256),
    "homography": np.array([[1.01, 0.012, -2.0], [-0.008, 0.995, 1.5], [2e-5, -1e-5, 1]]),
}


@pytest.mark.parametrize("kind", list(WARPS))
@pytest.mark.parametrize("mode", ["chain", "direct", "keyframe"])
def test_known_warp_is_recovered_to_a_tenth_of_a_pixel(texture, kind, mode):
    true = WARPS[kind]
    warped = cv2.warpPerspective(texture, true, (256, 256), borderMode=cv2.BORDER_REFLECT)
    stage = Flow(FlowConfig(mode=mode))
    assert len(stage.register(texture)) == 0  # first frame: nothing to register against
    motion = stage.register(warped)
    assert motion.success.tolist() == [True]
    assert corner_error(motion.to_current(1), true, 256, 256) < 0.1


@pytest.mark.parametrize("kind", ["translation", "rotation"])
def test_the_affine_model_recovers_an_affine_warp_and_stays_exactly_affine(texture, kind):
    from spot_framework.geometry import affine_part

    true = WARPS[kind]
    warped = cv2.warpPerspective(texture, true, (256, 256), borderMode=cv2.BORDER_REFLECT)
    stage = Flow(FlowConfig(model="affine", mode="chain"))
    stage.register(texture)
    motion = stage.register(warped)
    again = stage.register(cv2.warpPerspective(warped, true, (256, 256)))
    assert corner_error(motion.to_current(1), true, 256, 256) < 0.1
    # the last row exactly (0, 0, 1), and so is every product the window takes
    assert affine_part(motion.to_current(1)) is not None
    assert affine_part(again.to_current(2)) is not None


def test_featureless_frame_falls_back_to_identity_without_raising(texture):
    stage = Flow()
    stage.register(texture)
    motion = stage.register(np.full((256, 256), 128, np.uint8))
    assert motion.success.tolist() == [False]
    assert np.allclose(motion.to_current(1), np.eye(3))
    flat = Flow()
    flat.register(np.full((256, 256), 128, np.uint8))
    assert flat.register(texture).success.tolist() == [False]  # no corners to follow


def chained_to_first(steps: list[np.ndarray]) -> np.ndarray:
    """As the compensated baselines accumulate it: H_{t->0} = H_{t-1->0} H_{t-1->t}^-1."""
    to_first = np.eye(3)
    for step in steps:
        to_first = to_first @ np.linalg.inv(step)
    return to_first


@pytest.mark.slow
def test_keyframe_product_stays_within_a_tenth_of_a_pixel_over_1000_still_frames():
    # a still camera, textured background, squares moving across it
    sequence = SquaresSequence(SquaresOptions(frames=1000, size=96, squares=6, seed=5))
    images = [frame.image for frame in sequence.frames()]  # rendered once, for both modes

    def steps_of(stage: Flow) -> list[np.ndarray]:
        steps = []
        for image in images:
            motion = stage.register(image)
            if len(motion):
                steps.append(motion.previous_to_current)
        return steps

    to_first = chained_to_first(steps_of(Flow(FlowConfig(history=3))))
    assert corner_error(to_first, np.eye(3), 96, 96) < 0.1
    # the chain mode's product of the same estimates is what drifts
    chain_steps = steps_of(Flow(FlowConfig(history=3, mode="chain")))
    assert corner_error(chained_to_first(chain_steps), np.eye(3), 96, 96) > corner_error(
        to_first, np.eye(3), 96, 96
    )


def test_keyframe_mode_follows_a_moving_camera_and_renews_its_keyframe():
    sequence = SceneSequence(VISO, SceneOptions(frames=25, size=160, seed=11, drift=2.0))
    stage = Flow(FlowConfig(history=3))
    errors = []
    for frame in sequence.frames():
        motion = stage.register(frame.image)
        if len(motion):
            i = frame.index
            true = sequence.camera(i) @ np.linalg.inv(sequence.camera(i - 1))
            errors.append(corner_error(motion.previous_to_current, true, 160, 160))
            older = sequence.camera(i) @ np.linalg.inv(sequence.camera(i - len(motion)))
            assert corner_error(motion.to_current(len(motion)), older, 160, 160) < 0.5
    assert np.mean(errors) < 0.25  # 160 px frames: few corners
    # 2 px a frame along a diagonal: 20 % of a 160 px frame is gone within about 15 frames
    assert stage.keyframes >= 2


def test_history_composes_through_the_keyframe_exactly():
    # estimates are exact translations: every lag is the composition, whatever the mode
    shifts = [np.array([[1, 0, 0.5 * t], [0, 1, -0.25 * t], [0, 0, 1]]) for t in range(12)]

    def estimate(earlier: int, current: int, guess: np.ndarray) -> np.ndarray:
        return shifts[current] @ np.linalg.inv(shifts[earlier])

    for mode in ("chain", "direct", "keyframe"):
        history = MotionHistory(estimate, history=4, mode=mode, keyframe_overlap=0.97)
        for t in range(12):
            motion = history.update(t, (100, 100))
        for lag in range(1, 5):
            expected = shifts[11] @ np.linalg.inv(shifts[11 - lag])
            assert np.allclose(motion.to_current(lag), expected), (mode, lag)
        assert motion.success.all()
    # 0.56 px a frame of 100 px: the 0.97 overlap is crossed every few frames
    assert history.keyframes > 2


def test_a_lost_keyframe_falls_back_to_the_previous_frame_and_anchors_anew():
    def estimate(earlier: int, current: int, guess: np.ndarray) -> np.ndarray | None:
        if earlier == 0 and current >= 3:
            return None  # the first keyframe is lost from frame 3 on
        return np.array([[1, 0, float(current - earlier)], [0, 1, 0], [0, 0, 1]])

    history = MotionHistory(estimate, history=2, mode="keyframe")
    for t in range(6):
        motion = history.update(t, (100, 100))
    assert history.keyframes == 2  # frame 0, then frame 3
    assert np.allclose(motion.previous_to_current[0, 2], 1.0)
    assert motion.success.all()


def _shaking(errors_far_out: float) -> tuple[list[float], object]:
    """A camera that shakes out to 30 px and back, three times, on a 100 px frame, and
    an estimate that is exact except on frames more than 20 px out, where it is off
    by ``errors_far_out`` px (blur, where a shake is widest)."""
    positions = [0.0, 10, 20, 30, 20, 10, 0, 5, 0, 10, 25, 30, 25, 10, 0, 0, -10, -30, -10, 0, 0]

    def estimate(earlier: int, current: int, guess: np.ndarray) -> np.ndarray:
        error = errors_far_out if abs(positions[current]) > 20 else 0.0
        dx = positions[current] - positions[earlier] + error
        return np.array([[1, 0, dx], [0, 1, 0], [0, 0, 1]], float)

    return positions, estimate


@pytest.mark.parametrize("kept", [1, 8])
def test_a_shaking_camera_returns_to_its_first_keyframe_and_its_error_leaves(kept):
    positions, estimate = _shaking(errors_far_out=2.0)
    history = MotionHistory(estimate, history=2, mode="keyframe", keyframes=kept)
    place = np.eye(3)  # the first frame into the current one, as a compensator chains it
    drift = []
    for t in range(len(positions)):
        motion = history.update(t, (100, 100))
        if len(motion):
            place = motion.previous_to_current @ place
            drift.append(abs(place[0, 2] - positions[t]))
    # the keyframe changes on the first frame 30 px out (overlap 0.7 < 0.8), on an
    # estimate 2 px off
    assert history.keyframes >= 2
    centred = [drift[t - 1] for t, p in enumerate(positions) if t and p == 0]
    if kept == 1:  # each excursion's error stays for the rest of the video: 2 + 2 + 2 px
        assert history.returns == 0
        assert drift[-1] == pytest.approx(6.0)
    else:  # back within reach of the first keyframe: registered against it, exact again
        assert history.returns == 3
        assert max(centred) == pytest.approx(0.0, abs=1e-9)


def test_one_keyframe_kept_is_the_single_keyframe_rule():
    positions, estimate = _shaking(errors_far_out=1.5)
    single = MotionHistory(estimate, history=3, mode="keyframe")
    kept = MotionHistory(estimate, history=3, mode="keyframe", keyframes=1)
    for t in range(len(positions)):
        a, b = single.update(t, (100, 100)), kept.update(t, (100, 100))
        assert np.array_equal(a.homographies, b.homographies)
    assert single.returns == kept.returns == 0


def test_overlap_of_a_translation():
    shift = np.array([[1, 0, 10.0], [0, 1, -20.0], [0, 0, 1]])
    assert overlap(shift, 100, 200) == pytest.approx(0.9 * 0.9)
    assert overlap(np.eye(3), 100, 200) == 1.0


def test_a_still_camera_behind_movers_with_most_corners_stays_still_given_their_mask():
    # a faint background (few corners) and a textured block drifting right 2 px a frame:
    # the block carries most of the corners, so without its mask RANSAC follows it
    rng = np.random.default_rng(7)
    background = np.clip(128 + rng.normal(0, 2, (120, 160)), 0, 255).astype(np.uint8)
    for x, y in rng.integers(8, 110, size=(40, 2)):  # marks of the scene's own
        background[y : y + 4, x : x + 4] = 200
    block = np.clip(textured_background(40, 60, rng=rng, scale=2.0), 0, 255).astype(np.uint8)

    def frame(i: int) -> tuple[np.ndarray, np.ndarray]:
        image, mask = background.copy(), np.zeros(background.shape, bool)
        x = 40 + 2 * i
        image[40:80, x : x + 60], mask[40:80, x : x + 60] = block, True
        return image, mask

    def displacement(exclude: bool) -> float:
        stage = Flow(FlowConfig(history=3, exclude_foreground=exclude, max_scale_change=0.2))
        masks, worst = [], 0.0
        for i in range(14):
            image, mask = frame(i)
            if len(masks) >= 2:
                stage.observe_foreground(masks[-2])  # the pipeline's lag
            motion = stage.register(image)
            masks.append(mask)
            if i >= 4:  # from the second frame registered with a mask handed on
                worst = max(worst, corner_error(motion.to_current(1), np.eye(3), 160, 120))
        return worst

    assert displacement(exclude=False) > 1.0  # followed the block
    assert displacement(exclude=True) < 0.5  # its estimate's own noise, a few corners


def test_a_mask_over_most_of_the_frame_is_not_kept_out_of_the_flow(texture):
    stage = Flow(FlowConfig(exclude_foreground=True))
    for _ in range(2):  # the mask is carried into the last frame by their estimate
        stage.register(texture[:64, :64])
    stage.observe_foreground(np.ones((64, 64), bool))
    assert stage._background_of(np.zeros((64, 64), np.uint8)) is None
    half = np.zeros((64, 64), bool)
    half[:16] = True
    stage.observe_foreground(half)
    allowed = stage._background_of(np.zeros((64, 64), np.uint8))
    assert allowed is not None and not allowed[:18].any() and allowed[22:].all()


def test_the_observed_mask_is_carried_into_the_last_frame_by_their_estimate(texture):
    stage = Flow(FlowConfig(history=3, exclude_foreground=True))
    stage.register(texture[:96, 10:106])
    stage.register(texture[:96, 4:100])  # the scene 6 px to the right
    mask = np.zeros((96, 96), bool)
    mask[40:60, 20:30] = True  # a mover in the first frame
    stage.observe_foreground(mask)
    allowed = stage._background_of(stage.reduce(texture[:96, :96]))
    assert allowed is not None
    row = allowed[50]
    # at 26-36 in the last frame, grown by the 4 px margin: 22-40 (not 16-34)
    assert not row[23:39].any() and row[17] == 255 and row[41] == 255
