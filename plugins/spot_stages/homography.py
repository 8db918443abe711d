"""``spot.homography``: feature-based registration (thesis Algorithms 4.1, 4.1.1).

FAST keypoints, Suppression via Square Covering (SSC) to keep about ``n``
well-spread ones, ORB descriptors, brute-force Hamming matching, the best fraction
of the matches by distance, and ``findHomography`` with RANSAC. Each frame's
features are computed once and kept for every pair the frame is in.

Modes (the bookkeeping is :class:`spot_framework.generic.registration.MotionHistory`'s):

- ``chain`` (default, the thesis's): register each frame against the previous one
  only, and chain the products for older frames (``H_{t-k->t} = H_{t-1->t}
  H_{t-k->t-1}``); one registration per frame. With ``reanchor > 0`` the oldest frame
  is also registered directly every ``reanchor`` frames, and that estimate replaces
  the chained one.
- ``direct``: register every history frame against the current one (``history``
  registrations per frame), falling back to the chained estimate when one fails.
- ``keyframe`` (a departure): register each frame against a keyframe, one
  registration per frame like ``chain``, without the chain's drift.

A failed estimate (too few matches or inliers, a degenerate or wildly scaled matrix)
falls back to the chained estimate, then to identity, and is flagged in
``Motion.success``; it never raises.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import attrgetter
from typing import ClassVar, Literal

import cv2
import numpy as np
from pydantic import Field

from spot_framework.generic.registration import MotionHistory, plausible
from spot_framework.stages import StageConfig
from spot_framework.types import FloatArray, ImageArray, Motion


def ssc(
    points: np.ndarray,
    n: int,
    width: int,
    height: int,
    *,
    tolerance: float = 0.1,
) -> np.ndarray:
    """Suppression via Square Covering: indices of about ``n`` well-spread points.

    ``points`` must be sorted by response, strongest first. A binary search finds
    the square side ``w`` for which greedily keeping the strongest uncovered point
    and covering the ``w x w`` square around it keeps between ``n (1 - tolerance)``
    and ``n (1 + tolerance)`` points.

    A side whose count is certain to fall outside that band without the greedy pass
    is not run (the result is the same): at most one point can be kept in each block
    of ``reach + 1`` cells a side, and at least one per ``2 reach + 1`` cells a side of
    the occupied cells (each kept point covers that many); see :func:`_ssc_bounds`.

    References
    ----------
    Bailo, O., Rameau, F., Joo, K., Park, J., Bogdan, O., Kweon, I. S. (2018).
    Efficient adaptive non-maximal suppression algorithms for homogeneous spatial
    keypoint distribution. Pattern Recognition Letters 106, 53-60.
    """
    count = len(points)
    if count <= n:
        return np.arange(count)
    # search bounds of the square side, from the paper's closed form (Bailo et al., Eq. 6)
    exp1 = height + width + 2 * n
    exp2 = 4 * width + 4 * n + 4 * height * n + height * height + width * width
    exp2 += -2 * height * width + 4 * height * width * n
    sol1 = -round((exp1 + math.sqrt(exp2)) / (n - 1))
    sol2 = -round((exp1 - math.sqrt(exp2)) / (n - 1))
    high = max(sol1, sol2, 2)
    low = max(int(math.floor(math.sqrt(count / n))), 1)
    lo_n, hi_n = n * (1 - tolerance), n * (1 + tolerance)

    xs = points[:, 0].astype(np.int64)
    ys = points[:, 1].astype(np.int64)
    best: list[int] | int = list(range(min(count, n)))  # a side not yet run, or its points
    previous = -1
    while low <= high:
        side = (low + high) // 2
        if side == previous:
            break
        previous = side
        fewest, most = _ssc_bounds(xs, ys, side, width, height, hi_n)
        if most < lo_n or fewest > hi_n:  # outside the band whatever the greedy pass keeps
            size = most if most < lo_n else fewest
            kept_or_side: list[int] | int = side
        else:
            kept = _ssc_cover(xs, ys, side, width, height)
            if lo_n <= len(kept) <= hi_n:
                return np.array(kept, dtype=np.int64)
            size, kept_or_side = len(kept), kept
        if size < n:
            high = side - 1
        else:
            low = side + 1
        best = kept_or_side
    if isinstance(best, int):  # the search ended on a side it did not need to run
        best = _ssc_cover(xs, ys, best, width, height)
    return np.array(best, dtype=np.int64)


def _ssc_grid(side: int, width: int, height: int) -> tuple[float, int, int, int]:
    """SSC's grid for a square side: cell size, columns, rows, and the reach in cells."""
    cell = max(side / 2.0, 1.0)
    cols = int(math.floor(width / cell)) + 1
    rows = int(math.floor(height / cell)) + 1
    return cell, cols, rows, int(math.floor(side / cell))


def _ssc_bounds(
    xs: np.ndarray, ys: np.ndarray, side: int, width: int, height: int, above: float
) -> tuple[int, int]:
    """Bounds on how many points SSC's greedy pass keeps at ``side``, without running it.

    The lower bound is counted only where it could exceed ``above`` (0 otherwise).

    At most: two kept points are more than ``reach`` cells apart in x or y (the later
    one's cell is not covered), so each block of ``reach + 1`` cells a side holds at
    most one. At least: every point's cell is covered by a kept point, and each covers
    at most ``(2 reach + 1)^2`` cells, so the occupied cells need that many kept points.
    """
    cell, cols, rows, reach = _ssc_grid(side, width, height)
    block = reach + 1
    most = min(len(xs), -(-cols // block) * -(-rows // block))
    square = (2 * reach + 1) ** 2
    if -(-len(xs) // square) <= above:  # even one point per cell could not pass `above`
        return 0, most
    cells = (ys / cell).astype(np.int64) * cols + (xs / cell).astype(np.int64)
    occupied = int(np.count_nonzero(np.bincount(cells, minlength=rows * cols)))
    return -(-occupied // square), most


def _ssc_cover(xs: np.ndarray, ys: np.ndarray, side: int, width: int, height: int) -> list[int]:
    """SSC's greedy pass at one square side: the indices it keeps, in order."""
    cell, cols, rows, reach = _ssc_grid(side, width, height)
    covered = bytearray(rows * cols)
    cx = (xs / cell).astype(np.int64)
    cy = (ys / cell).astype(np.int64)
    # per point: its cell, and the first cell and width of the rows it covers (clipped
    # to the grid), all computed at once; the greedy pass is then only lookups and
    # slice fills
    c0 = np.maximum(cx - reach, 0)
    span = np.minimum(cx + reach, cols - 1) - c0 + 1
    r0 = np.maximum(cy - reach, 0)
    r1 = np.minimum(cy + reach, rows - 1)
    own = (cy * cols + cx).tolist()
    first = (r0 * cols + c0).tolist()
    last = (r1 * cols + c0).tolist()
    spans = span.tolist()
    fills = [b"\x01" * k for k in range(2 * reach + 2)]
    kept: list[int] = []
    keep = kept.append
    for index in range(len(own)):
        if covered[own[index]]:
            continue
        keep(index)
        wide = spans[index]
        fill = fills[wide]
        for start in range(first[index], last[index] + 1, cols):
            covered[start : start + wide] = fill
    return kept


class HomographyConfig(StageConfig):
    history: int = Field(
        7, ge=1, le=63, description="earlier frames given a homography (>= the window's h - 1)"
    )
    mode: Literal["chain", "direct", "keyframe"] = Field(
        "chain",
        description="'chain': one registration per frame, against the previous one; "
        "'direct': one per history frame; 'keyframe': one per frame, against a keyframe "
        "(no drift while it stands)",
    )
    keyframe_overlap: float = Field(
        0.8, gt=0, lt=1, description="keyframe mode: a new keyframe below this overlap"
    )
    keyframes: int = Field(
        1,
        ge=1,
        le=64,
        description="keyframe mode: keyframes kept; each frame is registered against the "
        "oldest it overlaps (a shaking camera returns to its first)",
    )
    reanchor: int = Field(
        0,
        ge=0,
        le=1000,
        description="chain mode: register the oldest frame directly every N frames",
    )
    fast_threshold: int = Field(10, ge=1, le=255, description="FAST intensity threshold")
    n: int = Field(1000, ge=8, le=100_000, description="keypoints kept by SSC per frame")
    ssc_tolerance: float = Field(0.1, gt=0, lt=1, description="SSC tolerance on n")
    ssc_candidates: int = Field(
        5,
        ge=1,
        le=1000,
        description="SSC sees only the strongest ssc_candidates * n FAST keypoints",
    )
    match_fraction: float = Field(
        0.3, gt=0, le=1, description="best fraction of the matches (by distance) kept"
    )
    ransac_threshold: float = Field(
        5.0, gt=0, le=100, description="RANSAC reprojection threshold, px"
    )
    min_inliers: int = Field(8, ge=4, le=10_000, description="fewest RANSAC inliers accepted")
    max_scale_change: float = Field(
        0.2, gt=0, lt=1, description="reject a homography scaling area by more than this fraction"
    )


def hamming_distances(rows: np.ndarray, columns: np.ndarray, block: int = 64) -> np.ndarray:
    """Hamming distances between binary descriptors (uint8, one per row), rows x columns.

    XOR and popcount over 64-bit words, a block of rows at a time so that the
    temporaries stay in cache; the counts of up to three words are summed in uint8 (at
    most 192), the rest added into the uint16 result (a 32-byte ORB descriptor differs
    in at most 256 bits).
    """
    width = rows.shape[1]
    word = np.uint64 if width % 8 == 0 else np.uint8
    left = np.ascontiguousarray(rows).view(word)
    right = np.ascontiguousarray(np.ascontiguousarray(columns).view(word).T)  # word-major
    words = left.shape[1]
    group = 3 if word is np.uint64 else 31  # popcounts summed in uint8 without overflow
    out = np.zeros((len(left), right.shape[1]), np.uint16)
    xor = np.empty((min(block, len(left)), right.shape[1]), word)
    count = np.empty(xor.shape, np.uint8)
    total = np.empty(xor.shape, np.uint8)
    for start in range(0, len(left), block):
        part = left[start : start + block]
        n = len(part)
        for first in range(0, words, group):
            for k in range(first, min(first + group, words)):
                np.bitwise_xor(part[:, k : k + 1], right[k][None, :], out=xor[:n])
                if k == first:
                    np.bitwise_count(xor[:n], out=total[:n])
                else:
                    np.bitwise_count(xor[:n], out=count[:n])
                    total[:n] += count[:n]
            out[start : start + n] += total[:n]
    return out


def cross_check_match(
    query: np.ndarray, train: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Brute-force Hamming matching with cross-check, from one distance matrix.

    The same matches, in the same order, as ``cv2.BFMatcher(cv2.NORM_HAMMING,
    crossCheck=True).match(query, train)``: a query descriptor and a train descriptor
    match when each is the other's nearest (the first, by index, on ties); ascending
    query index. OpenCV runs two nearest-neighbour searches for this; one matrix of
    distances serves both here, about 1.9x faster for 1,000 ORB descriptors a side.
    ``tests/spot_stages/test_homography.py`` checks the equality on ORB descriptors
    and on random ones with many ties.

    Returns query indices, train indices and distances.
    """
    if len(query) == 0 or len(train) == 0:
        nothing = np.zeros(0, np.intp)
        return nothing, nothing, np.zeros(0, np.uint16)
    distances = hamming_distances(train, query)  # rows: train, the long axis contiguous
    nearest_query = np.argmin(distances, axis=1)  # argmin keeps the first minimum
    nearest_train = np.argmin(distances, axis=0)
    queries = np.flatnonzero(nearest_query[nearest_train] == np.arange(len(query)))
    trains = nearest_train[queries]
    return queries, trains, distances[trains, queries]


_response = attrgetter("response")


@dataclass(frozen=True)
class _Features:
    points: np.ndarray  # (K, 2) float32
    descriptors: np.ndarray | None  # (K, 32) uint8


class Homography:
    """FAST + SSC + ORB + RANSAC homographies into the current frame (Algorithm 4.1.1).

    References
    ----------
    Rosten, E., Drummond, T. (2006). Machine learning for high-speed corner detection.
    Rublee, E., Rabaud, V., Konolige, K., Bradski, G. (2011). ORB: an efficient
    alternative to SIFT or SURF. ICCV.
    Bailo et al. (2018), see :func:`ssc`.
    """

    name: ClassVar[str] = "spot.homography"
    kind: ClassVar[str] = "registration"
    Config: ClassVar[type[HomographyConfig]] = HomographyConfig

    @classmethod
    def motion_lags_served(cls, config: HomographyConfig) -> int:
        """Homographies are kept for the ``history`` earlier frames, no further."""
        return int(config.history)

    def __init__(self, config: HomographyConfig | None = None) -> None:
        self.config = config or HomographyConfig()
        self._fast = cv2.FastFeatureDetector.create(
            threshold=self.config.fast_threshold, nonmaxSuppression=True
        )
        # descriptors of FAST keypoints (octave 0) only: one pyramid level gives the same
        # descriptors as ORB's default eight, without building the seven unused ones
        self._orb = cv2.ORB.create(nfeatures=self.config.n, nlevels=1)
        self.reset()

    def reset(self) -> None:
        self._motion: MotionHistory[_Features] = MotionHistory.of(self.estimate, self.config)

    def features(self, image: ImageArray) -> _Features:
        """FAST keypoints sorted by response, SSC, then ORB descriptors."""
        keypoints = self._fast.detect(image, None)
        if not keypoints:
            return _Features(np.zeros((0, 2), np.float32), None)
        # SSC wants the strongest first; the weakest beyond ssc_candidates * n rarely
        # survive it, and leaving them out makes SSC several times faster
        responses = np.fromiter(map(_response, keypoints), np.float32, len(keypoints))
        order = np.argsort(-responses, kind="stable")[: self.config.ssc_candidates * self.config.n]
        points = np.asarray(cv2.KeyPoint.convert(keypoints), dtype=np.float32)[order]
        height, width = image.shape[:2]
        keep = ssc(points, self.config.n, width, height, tolerance=self.config.ssc_tolerance)
        described, descriptors = self._orb.compute(image, [keypoints[i] for i in order[keep]])
        if descriptors is None or not described:
            return _Features(np.zeros((0, 2), np.float32), None)
        points = np.asarray(cv2.KeyPoint.convert(described), dtype=np.float32).reshape(-1, 2)
        return _Features(points, descriptors)

    def estimate(
        self, earlier: _Features, current: _Features, guess: FloatArray | None = None
    ) -> FloatArray | None:
        """The homography mapping ``earlier`` into ``current``, or None when unreliable.

        ``guess`` is not used: descriptors are matched over the whole frame."""
        c = self.config
        if earlier.descriptors is None or current.descriptors is None:
            return None
        queries, trains, distances = cross_check_match(earlier.descriptors, current.descriptors)
        if len(queries) < 4:
            return None
        # the best matches by distance, ties in query order (a stable sort)
        keep = max(int(len(queries) * c.match_fraction), min(len(queries), c.min_inliers))
        best = np.argsort(distances, kind="stable")[:keep]
        source = earlier.points[queries[best]]
        target = current.points[trains[best]]
        found, inliers = cv2.findHomography(source, target, cv2.RANSAC, c.ransac_threshold)
        if found is None or inliers is None or int(inliers.sum()) < c.min_inliers:
            return None
        homography = np.asarray(found, dtype=np.float64)
        return homography if plausible(homography, c.max_scale_change) else None

    def register(self, image: ImageArray) -> Motion:
        height, width = image.shape[:2]
        return self._motion.update(self.features(image), (width, height))
