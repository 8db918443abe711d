"""Registration recovers known warps; featureless frames fall back without raising."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from spot_stages.homography import (
    Homography,
    HomographyConfig,
    _ssc_bounds,
    _ssc_cover,
    cross_check_match,
    hamming_distances,
    ssc,
)


def corner_error(estimated: np.ndarray, true: np.ndarray, size: int) -> float:
    corners = np.array([[0, 0], [size, 0], [size, size], [0, size]], dtype=np.float64)

    def apply(h):
        p = np.c_[corners, np.ones(4)] @ h.T
        return p[:, :2] / p[:, 2:]

    return float(np.linalg.norm(apply(estimated) - apply(true), axis=1).mean())


def rotation(degrees: float, size: int) -> np.ndarray:
    matrix = cv2.getRotationMatrix2D((size / 2, size / 2), degrees, 1.0)
    return np.vstack([matrix, [0, 0, 1]])


WARPS = {
    "translation": np.array([[1, 0, 3.5], [0, 1, -2.25], [0, 0, 1]]),
    "rotation": rotation(1.5, 256),
    "homography": np.array([[1.01, 0.012, -2.0], [-0.008, 0.995, 1.5], [2e-5, -1e-5, 1]]),
}


@pytest.mark.parametrize("kind", list(WARPS))
@pytest.mark.parametrize("mode", ["chain", "direct", "keyframe"])
def test_known_warp_is_recovered(texture, kind, mode):
    true = WARPS[kind]
    warped = cv2.warpPerspective(texture, true, (256, 256), borderMode=cv2.BORDER_REFLECT)
    stage = Homography(HomographyConfig(mode=mode, n=500))
    assert len(stage.register(texture)) == 0  # first frame: nothing to register against
    motion = stage.register(warped)
    assert motion.success.tolist() == [True]
    assert corner_error(motion.to_current(1), true, 256) < 0.5


def test_chain_composes_older_frames(texture):
    step = WARPS["translation"]
    stage = Homography(HomographyConfig(n=500, history=3))
    frames = [texture]
    for _ in range(3):
        frames.append(
            cv2.warpPerspective(frames[-1], step, (256, 256), borderMode=cv2.BORDER_REFLECT)
        )
    for frame in frames:
        motion = stage.register(frame)
    assert len(motion) == 3
    two_steps = step @ step
    assert corner_error(motion.to_current(2), two_steps, 256) < 1.0
    assert corner_error(motion.to_current(3), two_steps @ step, 256) < 1.5


def test_featureless_frame_reports_failure_and_falls_back(texture):
    stage = Homography(HomographyConfig(n=500))
    stage.register(texture)
    flat = np.full((256, 256), 128, np.uint8)
    motion = stage.register(flat)
    assert motion.success.tolist() == [False]
    assert np.allclose(motion.to_current(1), np.eye(3))
    # and the next good frame registers again
    motion = stage.register(texture)
    assert motion.success[0] == False  # noqa: E712 - the flat frame has no features
    assert motion.success.shape == (2,)


def test_ssc_keeps_about_n_spread_points():
    rng = np.random.default_rng(0)
    points = rng.uniform(0, 500, (4000, 2))
    keep = ssc(points, 200, 500, 500, tolerance=0.1)
    assert 180 <= len(keep) <= 220
    assert keep[0] == 0  # the strongest point always survives
    kept = points[keep]
    nearest = np.sort(np.linalg.norm(kept[:, None] - kept[None], axis=2), axis=1)[:, 1]
    random_pick = points[: len(keep)]
    nearest_random = np.sort(
        np.linalg.norm(random_pick[:, None] - random_pick[None], axis=2), axis=1
    )[:, 1]
    assert nearest.min() > nearest_random.min()  # spread out, unlike the first n


def _ssc_plain(points, n, width, height, tolerance):
    """Bailo et al.'s SSC written as plainly as possible: a 2D grid of covered cells."""
    count = len(points)
    if count <= n:
        return list(range(count))
    exp1 = height + width + 2 * n
    exp2 = 4 * width + 4 * n + 4 * height * n + height * height + width * width
    exp2 += -2 * height * width + 4 * height * width * n
    high = max(
        -round((exp1 + math.sqrt(exp2)) / (n - 1)), -round((exp1 - math.sqrt(exp2)) / (n - 1)), 2
    )
    low = max(int(math.floor(math.sqrt(count / n))), 1)
    best, previous = list(range(min(count, n))), -1
    while low <= high:
        side = (low + high) // 2
        if side == previous:
            break
        previous = side
        cell = max(side / 2.0, 1.0)
        grid = np.zeros((int(height // cell) + 1, int(width // cell) + 1), bool)
        reach = int(side // cell)
        kept = []
        for index, (x, y) in enumerate(points.astype(np.int64)):
            r, c = int(y / cell), int(x / cell)
            if not grid[r, c]:
                kept.append(index)
                grid[max(r - reach, 0) : r + reach + 1, max(c - reach, 0) : c + reach + 1] = True
        if n * (1 - tolerance) <= len(kept) <= n * (1 + tolerance):
            return kept
        low, high = (side + 1, high) if len(kept) >= n else (low, side - 1)
        best = kept
    return best


@pytest.mark.parametrize("seed", range(6))
def test_ssc_equals_the_plain_algorithm(seed):
    rng = np.random.default_rng(seed)
    width, height = int(rng.integers(40, 600)), int(rng.integers(40, 600))
    points = np.stack([rng.uniform(0, width, 3000), rng.uniform(0, height, 3000)], axis=1).astype(
        np.float32
    )
    # tolerance 0 seldom hits n exactly: the search then ends on its last pass, often
    # one with too many points (which ssc stops early and redoes whole)
    cases = [(int(rng.integers(5, 500)), t) for t in (0.1, 0.3, 0.0, 0.0)]
    for n, tolerance in cases:
        expected = _ssc_plain(points, n, width, height, tolerance)
        assert ssc(points, n, width, height, tolerance=tolerance).tolist() == expected


def _uniform_points(seed, count, width, height):
    rng = np.random.default_rng(seed)
    return np.stack([rng.uniform(0, width, count), rng.uniform(0, height, count)], axis=1).astype(
        np.float32
    )


@pytest.mark.parametrize(("width", "height", "count"), [(300, 200, 3000), (1024, 1024, 5000)])
def test_ssc_bounds_hold_for_every_side(width, height, count):
    points = _uniform_points(1, count, width, height)
    xs, ys = points[:, 0].astype(np.int64), points[:, 1].astype(np.int64)
    for side in (1, 2, 3, 5, 8, 13, 16, 21, 31, 47):
        fewest, most = _ssc_bounds(xs, ys, side, width, height, 0)
        kept = len(_ssc_cover(xs, ys, side, width, height))
        assert fewest <= kept <= most, side


@pytest.mark.parametrize(
    ("seed", "width", "height", "count", "n", "tolerance"),
    [
        (94, 51, 102, 2925, 316, 0.0),  # the search ends on a side the bounds skipped
        (142, 44, 45, 1678, 47, 0.05),  # the same, with a tolerance
        (3, 1024, 1024, 5000, 1000, 0.1),  # the stage's own sizes: the first side skipped
    ],
)
def test_ssc_skipping_sides_keeps_the_plain_algorithms_answer(
    seed, width, height, count, n, tolerance
):
    points = _uniform_points(seed, count, width, height)
    expected = _ssc_plain(points, n, width, height, tolerance)
    assert ssc(points, n, width, height, tolerance=tolerance).tolist() == expected


def _opencv_cross_check(query, train):
    matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(query, train)
    return (
        [m.queryIdx for m in matches],
        [m.trainIdx for m in matches],
        [int(m.distance) for m in matches],
    )


def test_hamming_distances_equal_opencv_norms():
    rng = np.random.default_rng(3)
    rows = rng.integers(0, 256, (70, 32), dtype=np.uint8)  # more than one block
    columns = rng.integers(0, 256, (9, 32), dtype=np.uint8)
    columns[0] = ~rows[0]  # all 256 bits differ: beyond uint8
    expected = [[cv2.norm(r, c, cv2.NORM_HAMMING) for c in columns] for r in rows]
    assert hamming_distances(rows, columns).tolist() == expected
    odd = rng.integers(0, 256, (5, 7), dtype=np.uint8)  # width not a multiple of 8 bytes
    expected = [[cv2.norm(r, c, cv2.NORM_HAMMING) for c in odd] for r in odd]
    assert hamming_distances(odd, odd).tolist() == expected
    wide = rng.integers(0, 256, (4, 45), dtype=np.uint8)  # bytes summed in two groups
    other = wide.copy()
    other[0] = ~wide[0]  # 360 bits differ
    expected = [[cv2.norm(r, c, cv2.NORM_HAMMING) for c in other] for r in wide]
    assert hamming_distances(wide, other).tolist() == expected


@pytest.mark.parametrize("seed", range(6))
def test_cross_check_equals_opencv_with_many_ties(seed):
    # few distinct bit patterns, so that distances tie often: the tie rules matter
    rng = np.random.default_rng(seed)
    for _ in range(20):
        count, other = (int(v) for v in rng.integers(1, 120, 2))
        pattern = rng.integers(0, 256, (1, 32))
        query = (rng.integers(0, 2, (count, 32)) * pattern).astype(np.uint8)
        if rng.random() < 0.5:  # unrelated: many one-sided nearest neighbours
            train = (rng.integers(0, 2, (other, 32)) * pattern).astype(np.uint8)
        else:  # noisy copies: many mutual ones
            train = query[rng.integers(0, count, other)]
            train[rng.random(train.shape) < 0.05] ^= np.uint8(1 << int(rng.integers(0, 8)))
        found = [a.tolist() for a in cross_check_match(query, train)]
        assert found == list(_opencv_cross_check(query, train))


def test_cross_check_equals_opencv_on_orb_descriptors(texture):
    warped = cv2.warpPerspective(texture, WARPS["homography"], (256, 256))
    stage = Homography(HomographyConfig(n=500))
    earlier, current = stage.features(texture), stage.features(warped)
    assert len(earlier.points) > 100 and len(current.points) > 100
    found = [a.tolist() for a in cross_check_match(earlier.descriptors, current.descriptors)]
    expected = _opencv_cross_check(earlier.descriptors, current.descriptors)
    assert found == list(expected) and len(found[0]) > 50


def test_cross_check_with_no_descriptors_on_one_side_matches_nothing():
    some = np.random.default_rng(0).integers(0, 256, (5, 32), dtype=np.uint8)
    none = np.zeros((0, 32), np.uint8)
    for query, train in ((some, none), (none, some)):
        # (OpenCV's matcher raises here; the stage never asks, but the function is public)
        assert [len(a) for a in cross_check_match(query, train)] == [0, 0, 0]


def test_one_pyramid_level_gives_orbs_own_descriptors_of_fast_keypoints(texture):
    # the stage builds ORB with nlevels=1 (faster): FAST keypoints sit on octave 0,
    # so ORB's default pyramid of eight levels gives the very same descriptors
    stage = Homography(HomographyConfig(n=300))
    features = stage.features(texture)
    keypoints = stage._fast.detect(texture, None)
    described = {k.pt for k in keypoints}
    assert {tuple(p) for p in features.points.tolist()} <= described
    chosen = [k for k in keypoints if k.pt in {tuple(p) for p in features.points.tolist()}]
    full = cv2.ORB.create(nfeatures=300)  # OpenCV's defaults: 8 levels, scale 1.2
    ours, mine = stage._orb.compute(texture, chosen)
    theirs, reference = full.compute(texture, chosen)
    assert len(ours) == len(theirs) > 100
    assert [k.pt for k in ours] == [k.pt for k in theirs]
    assert np.array_equal(mine, reference)
