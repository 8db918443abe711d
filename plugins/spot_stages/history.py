"""``spot.history``: Spot's motion detection (thesis Algorithms 4, 4.1.2 to 4.8).

The window is the ``h`` most recent preprocessed frames, the current one included:
``h - 1`` history frames warped into the current frame's coordinates, then the
current frame, giving ``h - 1`` consecutive pairs. Nothing is output until the
window is full.

Readings of the thesis where it is ambiguous (each documented in ``docs/spot.md``):

- Weights ``W`` count the pairs in which a pixel *changed* (``|q_i - q_{i-1}| > 1``),
  as in Ray & Chakraborty and as Algorithms 4.6.1 and 4.7 require; the printed
  formula of Algorithm 4.3 counts the *stable* pairs, available as
  ``weights="stable"``.
- Dissimilarity ``D`` is the sum of ``|P_i - P_{i-1}|`` over the changed pairs,
  divided by the number of pairs ``h - 1`` (the thesis's "average change").
- Intersect keeps the older frame's pixel where a pair is stable (the authors' code
  kept the unstable ones); union fills from the newest pair to the oldest, tracking
  "no value" with a mask rather than with intensity 0.
- Levels with ``x = 255 / 3``: low ``<= floor(x)``, medium strictly between
  ``floor(x)`` and ``floor(2x)`` (the thesis prints ``or``: read ``and``), high
  ``>= floor(2x)``.
- The validity masks of *all* warped history frames are ANDed.

Options that depart from the thesis (each off by default, so ``spot`` is the thesis;
``spot-plus`` uses the memory gate, docs/spot.md has the ablation):

- ``levels = "noise"``: Algorithm 4.7's cuts in units of the measured noise.
- ``gate``: a moving pixel must also differ from a background by more than ``gate``
  noise sigmas; ``gate_against`` picks the window's own background or one remembered
  across frames (registered each frame, refreshed where the window is stable and
  nothing moves), which puts the mask on the object in the current frame;
  ``spread_rate`` learns each pixel's own spread about the memory (fine texture that
  registration cannot align exactly, swaying leaves) and gates at the larger of it
  and the frame's noise.
- ``grow``: keep each gated region the moving rule touches whole.
"""

from __future__ import annotations

import math
from collections import deque
from typing import ClassVar, Literal

import cv2
import numpy as np
from pydantic import Field

from spot_framework.geometry import affine_part, invert_map, is_identity, transform_points, warp
from spot_framework.stages import StageConfig
from spot_framework.types import Foreground, ImageArray, Motion


class HistoryConfig(StageConfig):
    h: int = Field(8, ge=2, le=64, description="window length, current frame included")
    s: int = Field(40, ge=2, le=255, description="quantization levels, q = floor(P s / 255)")
    weights: Literal["changes", "stable"] = Field(
        "changes",
        description="W counts the pairs that changed (meaning), or the stable ones (as printed)",
    )
    interpolation: Literal["linear", "nearest"] = Field(
        "linear", description="interpolation of warpPerspective for the history frames"
    )
    levels: Literal["thesis", "noise"] = Field(
        "thesis",
        description="Algorithm 4.7's level cuts: 'thesis', 255/3 and 2*255/3; 'noise', "
        "level_k and 2*level_k times the frame difference's measured noise",
    )
    level_k: float = Field(
        3.0, gt=0, le=50, description="with levels='noise': the low cut in noise sigmas"
    )
    gate: float = Field(
        0.0,
        ge=0,
        le=50,
        description="keep a moving pixel only where the current frame differs from the "
        "background by more than this many noise sigmas (0: no gate, the thesis)",
    )
    gate_against: Literal["window", "memory"] = Field(
        "window",
        description="the background the gate compares with: 'window', the window's own "
        "(Algorithm 4.5); 'memory', one kept across frames, registered each frame and "
        "refreshed wherever every pair of the window is stable",
    )
    spread_rate: float = Field(
        0.0,
        ge=0,
        le=1,
        description="with gate_against='memory': learn each pixel's own spread about the "
        "memory at this rate, and gate at the larger of it and the frame's noise (0: off)",
    )
    grow: bool = Field(
        False,
        description="with a gate: keep every connected gated region that the moving rule "
        "touches, whole (the object's inside too), not only the moving rule's pixels",
    )


def quantize_table(s: int) -> np.ndarray:
    """Lookup table of ``q = floor(P * s / 255)`` for every uint8 ``P`` (Algorithm 4.2)."""
    return np.floor(np.arange(256) * s / 255.0).astype(np.uint8)


def _difference_noise(current: np.ndarray, previous: np.ndarray, valid: np.ndarray) -> float:
    """Robust sigma of ``current - previous`` (median absolute value / 0.6745, on every
    fourth pixel of each fourth row where both frames have data): the frame
    difference's noise, which moving targets, being few pixels, barely shift."""
    step = (slice(None, None, 4), slice(None, None, 4))
    # the difference of the sampled pixels alone (the same values, a sixteenth the work)
    difference = cv2.absdiff(
        np.ascontiguousarray(current[step]), np.ascontiguousarray(previous[step])
    )[valid[step]]
    if difference.size == 0:
        return 1.0
    return max(float(np.median(difference)) / 0.6745, 0.5)


_BAND_PIXELS = 131_072  # pixels per band of the per-pixel rule (128 rows of a 1024 px frame)


def _copy_where(destination: np.ndarray, source: np.ndarray, where: np.ndarray) -> None:
    """``np.copyto(destination, source, where=where)``, through OpenCV's masked copy:
    the same pixels, some fifty times faster on a scattered mask."""
    result = cv2.copyTo(source, where.view(np.uint8), destination)
    if result is not destination:  # OpenCV wrote elsewhere (not expected for C-order arrays)
        np.copyto(destination, result)


def _ones(height: int, width: int, cache: dict[tuple[int, int], np.ndarray] = {}) -> np.ndarray:  # noqa: B006
    """A read-only frame of ones, kept per size (the source of every coverage warp)."""
    ones = cache.get((height, width))
    if ones is None:
        ones = np.ones((height, width), np.uint8)
        ones.flags.writeable = False
        cache[(height, width)] = ones
    return ones


Region = tuple[slice, slice]


def _coverage(homography: np.ndarray, height: int, width: int) -> list[tuple[Region, np.ndarray]]:
    """Where a frame warped by ``homography`` has data, as the parts of the frame that
    are not covered whole: ``warpPerspective`` of a frame of ones with nearest
    interpolation (uint8, 1 where covered), on the border strips only.

    The interior rectangle ``r`` pixels in from every edge is covered whole when its
    four corners map (by the inverse, as OpenCV maps) at least half a pixel inside the
    frame: a homography whose denominator keeps its sign on a convex region maps it to
    the convex hull of its corners' images. ``r`` starts at the largest displacement
    of a corner and doubles until that holds; only the strips outside it are warped.
    Everything outside the returned regions is covered; on a large motion the one
    region is the whole frame.
    """
    ones = _ones(height, width)
    # the inverse as warpPerspective computes it (cv::invert, LU); an affine map's, exact
    inverse: np.ndarray = (
        invert_map(homography)
        if affine_part(homography) is not None
        else np.asarray(cv2.invert(np.asarray(homography, np.float64))[1], np.float64)
    )

    def warped(x0: int, y0: int, x1: int, y1: int) -> tuple[Region, np.ndarray]:
        shift = np.array([[1.0, 0.0, x0], [0.0, 1.0, y0], [0.0, 0.0, 1.0]])
        values = warp(
            ones,
            inverse @ shift,
            (x1 - x0, y1 - y0),
            flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
        )
        return (slice(y0, y1), slice(x0, x1)), values

    frame = np.array([[0, 0], [width - 1, 0], [width - 1, height - 1], [0, height - 1]], float)
    reach = float(np.abs(transform_points(inverse, frame) - frame).max())
    r = int(np.ceil(reach)) + 2
    while 4 * r < min(height, width):
        inner = np.array(
            [[r, r], [width - 1 - r, r], [width - 1 - r, height - 1 - r], [r, height - 1 - r]],
            float,
        )
        denominators = inner @ inverse[2, :2] + inverse[2, 2]
        mapped = transform_points(inverse, inner)
        if (
            np.all(denominators > 0)
            and np.all(mapped >= 0.0)
            and np.all(mapped[:, 0] <= width - 1)
            and np.all(mapped[:, 1] <= height - 1)
        ):
            break
        r *= 2
    else:  # large motion: warp the whole frame
        return [warped(0, 0, width, height)]
    return [
        warped(0, 0, width, r),
        warped(0, height - r, width, height),
        warped(0, r, r, height - r),
        warped(width - r, r, width, height - r),
    ]


def _covered(homography: np.ndarray, height: int, width: int) -> np.ndarray:
    """Where a frame warped by ``homography`` has data (bool): :func:`_coverage` whole."""
    mask = np.ones((height, width), np.uint8)
    for region, values in _coverage(homography, height, width):
        mask[region] = values
    covered: np.ndarray = mask.view(bool)
    return covered


def _and_covered(valid: np.ndarray, homography: np.ndarray) -> None:
    """``valid &= _covered(homography, ...)``, in place, on the uncovered parts alone."""
    height, width = valid.shape
    for region, values in _coverage(homography, height, width):
        valid[region] &= values.view(bool)


def _band_rows(height: int, width: int) -> int:
    """Rows per band: about ``_BAND_PIXELS`` pixels, at least one row, at most all."""
    return min(height, max(1, _BAND_PIXELS // width))


def _bands(height: int, width: int) -> list[slice]:
    """Rows cut into bands of :func:`_band_rows` rows."""
    band = _band_rows(height, width)
    return [slice(top, min(top + band, height)) for top in range(0, height, band)]


def _over_spread(
    deviation: np.ndarray, spread: np.ndarray, sigma: float, gate: float
) -> np.ndarray:
    """``deviation > gate * max(1.2533 spread, sigma)``, float32, a band at a time (a
    Gaussian's sigma is 1.2533 times its mean absolute deviation)."""
    gated = np.empty(deviation.shape, bool)
    height, width = deviation.shape
    cut = np.empty((_band_rows(height, width), width), np.float32)
    for rows in _bands(height, width):
        part = cut[: rows.stop - rows.start]
        np.multiply(spread[rows], np.float32(1.2533), out=part)
        np.maximum(part, np.float32(sigma), out=part)
        part *= np.float32(gate)
        np.greater(deviation[rows], part, out=gated[rows])
    return gated


def _learn_spread(
    spread: np.ndarray, deviation: np.ndarray, rate: float, moving: np.ndarray
) -> None:
    """``spread += rate * (deviation - spread)`` where nothing moves, in place, a band at
    a time."""
    height, width = spread.shape
    update = np.empty((_band_rows(height, width), width), np.float32)
    still = np.empty(update.shape, bool)
    for rows in _bands(height, width):
        n = rows.stop - rows.start
        part = update[:n]
        np.subtract(deviation[rows], spread[rows], out=part)
        part *= np.float32(rate)
        part += spread[rows]
        np.logical_not(moving[rows], out=still[:n])
        _copy_where(spread[rows], part, still[:n])


def _reconstruct(region: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """The connected components (8-connected) of ``region`` that contain a seed."""
    count, found = cv2.connectedComponents(region.view(np.uint8), connectivity=8)
    labels = np.asarray(found, dtype=np.int32)
    keep = np.zeros(count, dtype=bool)
    keep[labels[seeds]] = True
    keep[0] = False
    result: np.ndarray = keep[labels]
    return result


class History:
    """Ray–Chakraborty history background with camera-motion compensation.

    Implements thesis Algorithms 4 (motion detection), 4.1.2 (transform frame),
    4.2 (quantize), 4.3 (weights), 4.4 (dissimilarity), 4.5.1 and 4.5.2
    (intersect and union), 4.6 and 4.6.1 (subtract, zero weights), 4.7 (moving
    foreground) and 4.8 (apply masks). Registration is the registration stage's
    job: this stage uses the homographies it is given.

    References
    ----------
    Crutchfield, C. L. (2023). UCSD thesis, Section 2.4.
    Ray, K. S., Chakraborty, S. (2017). An efficient approach for object detection
    and tracking of objects in a video with variable background. arXiv:1706.02672.
    """

    name: ClassVar[str] = "spot.history"
    kind: ClassVar[str] = "background"
    Config: ClassVar[type[HistoryConfig]] = HistoryConfig

    @classmethod
    def motion_lags(cls, config: HistoryConfig) -> int:
        """The window's oldest frame is ``h - 1`` frames back (Algorithm 4.1.2)."""
        return int(config.h) - 1

    def __init__(self, config: HistoryConfig | None = None) -> None:
        self.config = config or HistoryConfig()
        self._table = quantize_table(self.config.s)
        self._history: deque[ImageArray] = deque(maxlen=self.config.h - 1)
        self._memory: np.ndarray | None = None
        self._spread: np.ndarray | None = None
        self._flags = (
            cv2.INTER_LINEAR if self.config.interpolation == "linear" else cv2.INTER_NEAREST
        )

    def reset(self) -> None:
        self._history.clear()
        self._memory = None
        self._spread = None

    @staticmethod
    def _warp(
        frame: np.ndarray, homography: np.ndarray, flags: int, border: float = 0
    ) -> np.ndarray:
        """``frame`` in the current frame's coordinates; outside it, ``border``."""
        height, width = frame.shape[:2]
        return warp(frame, homography, (width, height), flags=flags, border_value=border)

    def _remembered(
        self,
        image: ImageArray,
        motion: Motion,
        window_background: np.ndarray,
        has_value: np.ndarray,
    ) -> np.ndarray:
        """The background kept across frames, in the current frame's coordinates.

        It starts as the first full window's background (the current frame where that
        has no value); each frame it is registered by the previous-to-current
        homography, and where it has no data (a border the camera uncovered) the
        current frame fills it. The caller refreshes it where the window is stable.
        """
        if self._memory is None:
            return np.where(has_value, window_background, image)
        homography = motion.previous_to_current
        if is_identity(homography, atol=1e-9):
            return self._memory
        warped = self._warp(self._memory, homography, self._flags)
        height, width = image.shape[:2]
        _copy_where(warped, image, ~_covered(homography, height, width))
        return warped

    def _spread_of(self, motion: Motion, sigma: float) -> np.ndarray:
        """Each pixel's mean absolute deviation from the memory, registered into the
        current frame; it starts at the frame's noise (and so does an uncovered border)."""
        start = np.float32(sigma / 1.2533)
        if self._spread is None:
            height, width = self._history[0].shape[:2]
            return np.full((height, width), start, np.float32)
        homography = motion.previous_to_current
        if is_identity(homography, atol=1e-9):
            return self._spread
        return self._warp(self._spread, homography, cv2.INTER_LINEAR, float(start))

    def _warp_window(
        self, image: ImageArray, motion: Motion
    ) -> tuple[list[np.ndarray], np.ndarray]:
        """Algorithm 4.1.2: history frames in the current frame's coordinates.

        Returns the window oldest first (current frame last) and the AND of all the
        validity masks (Algorithm 4.8).
        """
        height, width = image.shape[:2]
        valid = np.ones((height, width), dtype=bool)
        window: list[np.ndarray] = []
        count = len(self._history)
        for position, frame in enumerate(self._history):
            lag = count - position  # the oldest frame is `count` steps back
            homography = motion.to_current(lag)
            if is_identity(homography, atol=1e-9):
                window.append(frame)
                continue
            window.append(self._warp(frame, homography, self._flags))
            # M_i <- warp_perspective(ones, T_i); nearest, so a partial pixel is invalid
            # (ANDed on the border strips where M_i can be 0: the same masks' AND)
            _and_covered(valid, homography)
        window.append(image)
        return window, valid

    def _rule(
        self,
        window: list[np.ndarray],
        cuts: tuple[float, float],
        changes: np.ndarray,
        background: np.ndarray,
        has_value: np.ndarray,
        subtracted: np.ndarray,
        moving: np.ndarray,
    ) -> None:
        """Algorithms 4.2 to 4.7 on some rows of the window (oldest first, current frame
        last), into the given outputs: the count of changed pairs, the background and
        where it has a value, the subtraction, and the moving mask."""
        c = self.config
        pairs = c.h - 1
        image = window[-1]
        shape = image.shape
        # Algorithm 4.2: q_i = floor(P_i s / 255), one lookup per frame
        quantized = [cv2.LUT(frame, self._table) for frame in window]

        # Algorithms 4.3 and 4.4: weights and dissimilarity over consecutive pairs
        changes.fill(0)
        dissimilarity = np.zeros(shape, dtype=np.uint16)
        # Algorithms 4.5.1 and 4.5.2: the newest stable pair fills the background first
        background.fill(0)
        has_value.fill(False)
        fill = np.empty(shape, dtype=bool)
        changed = np.empty(shape, dtype=bool)
        difference = np.empty(shape, dtype=np.uint8)
        for i in range(pairs, 0, -1):  # newest pair first
            cv2.absdiff(quantized[i], quantized[i - 1], dst=difference)
            np.greater(difference, 1, out=changed)
            changes += changed
            cv2.absdiff(window[i], window[i - 1], dst=difference)
            # D_i[M_i] <- 0 where the pair is stable (in place, no masked indexing)
            np.multiply(difference, changed, out=difference)
            np.add(dissimilarity, difference, out=dissimilarity)
            np.logical_or(changed, has_value, out=fill)  # fill: stable, and no value yet
            np.logical_not(fill, out=fill)
            _copy_where(background, window[i - 1], fill)  # I_ij <- H'_i[M_ij], older
            has_value |= fill
        weights = changes if c.weights == "changes" else (pairs - changes).astype(np.uint8)

        # Algorithms 4.6 and 4.6.1: zero what moved in every pair, then subtract
        always = weights >= pairs
        cv2.absdiff(image, background, dst=subtracted)  # |P'_t - U'_t| ...
        # ... is 0 where both are zeroed or U has no value (in place, no masked indexing)
        np.greater(has_value, always, out=fill)  # has a value and not always moving
        np.multiply(subtracted, fill, out=subtracted)

        # Algorithm 4.7: three-level rule
        low, high = cuts
        third = pairs // 3

        def levels(values: np.ndarray, scale: int = 1) -> np.ndarray:
            # 0 (low, <= floor(x)), 1 (medium), 2 (high, >= floor(2x)), of values / scale;
            # the values are integers, so "> low" is "> floor(low)" and ">= high" is
            # ">= ceil(high)": integer comparisons, never a float image
            level: np.ndarray = np.greater(values, math.floor(low * scale)).view(np.uint8)
            level += np.greater_equal(values, math.ceil(high * scale)).view(np.uint8)
            return level

        a_level = levels(subtracted)
        # the mean change D_t / n against the levels, as D_t against n times them: the
        # same comparisons (D_t and n are integers), without a float image
        d_level = levels(dissimilarity, pairs)
        w_low = weights <= third
        w_medium = weights > third
        w_medium &= weights < pairs
        np.greater_equal(a_level, d_level, out=moving)
        moving &= w_medium
        strictly = np.greater(a_level, d_level)
        strictly &= w_low
        moving |= strictly

    def apply(self, image: ImageArray, motion: Motion) -> Foreground:
        if image.ndim != 2:
            raise ValueError("spot.history needs a grey image: use spot.blur_gray before it")
        c = self.config
        if len(self._history) < c.h - 1:
            self._history.append(image)
            return Foreground.empty(*image.shape[:2])
        window, valid = self._warp_window(image, motion)
        self._history.append(image)

        # the frame difference's noise, for the options measured against it
        noise = c.levels == "noise" or c.gate > 0
        sigma = _difference_noise(window[-1], window[-2], valid) if noise else 1.0

        # Algorithm 4.7's cuts
        if c.levels == "thesis":
            x = 255.0 / 3.0
            low, high = float(np.floor(x)), float(np.floor(2 * x))
        else:  # cuts in units of the noise of a frame difference, so faint targets reach them
            low, high = c.level_k * sigma, 2 * c.level_k * sigma

        # Algorithms 4.2 to 4.7 are per pixel: run them a band of rows at a time, so that
        # the dozen images they go through stay in the processor's cache
        height, width = image.shape[:2]
        changes = np.empty((height, width), np.uint8)
        background = np.empty((height, width), np.uint8)
        has_value = np.empty((height, width), bool)
        subtracted = np.empty((height, width), np.uint8)
        moving = np.empty((height, width), bool)
        for rows in _bands(height, width):
            self._rule(
                [frame[rows] for frame in window],
                (low, high),
                changes[rows],
                background[rows],
                has_value[rows],
                subtracted[rows],
                moving[rows],
            )

        if c.gate > 0:  # the object is where the current frame differs from the background
            if c.gate_against == "memory":
                memory = self._remembered(image, motion, background, has_value)
                deviation = cv2.absdiff(image, memory)
                if c.spread_rate > 0:
                    spread = self._spread_of(motion, sigma)
                    gated = _over_spread(deviation, spread, sigma, c.gate)
                else:
                    gated = deviation > math.floor(c.gate * sigma)  # integers: the same
            else:
                gated = subtracted > math.floor(c.gate * sigma)
            if c.grow:
                moving = _reconstruct(gated, moving & gated)
            else:
                moving &= gated
            if c.gate_against == "memory":  # refreshed where stable in every pair, and
                # not where the object is (a slow object's inside is stable too)
                if c.spread_rate > 0:  # each pixel's spread, learnt where nothing moves
                    _learn_spread(spread, deviation, c.spread_rate, moving)
                    self._spread = spread
                refresh = changes == 0
                refresh &= ~moving
                _copy_where(memory, image, refresh)
                self._memory = memory

        # Algorithm 4.8: only where every warped history frame had data
        moving &= valid
        return Foreground(moving, valid)
