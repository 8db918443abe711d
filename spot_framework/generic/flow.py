"""``generic.flow``: registration by sparse optical flow (a departure from the thesis).

Shi-Tomasi corners of an earlier frame, spread over it, followed into the current one
by pyramidal Lucas-Kanade from where the last estimate puts them, both on the frame
reduced by ``scale`` (frames whose reduced side would fall under ``min_side`` are
followed at full size); the homography fitted to the tracks by RANSAC at about a pixel
of the full frame. Where the thesis's registration
(``spot.homography``: FAST, SSC, ORB, Hamming matching, RANSAC at 5 px) describes
every frame and matches descriptors, this follows one set of corners by the image
itself: cheaper, and sub-pixel by construction. The flow assumes constant brightness,
so the current frame is scaled to the earlier one's mean grey level first (a global
illumination change, as of a passing cloud or the sun, is then no motion).
``benchmarks/bench_registration.py`` measures both registrations (time per frame and
corner error against known motion).

The modes are :class:`~spot_framework.generic.registration.MotionHistory`'s; the
default, ``keyframe``, follows the keyframe's corners into each frame, so corners are
found only when a frame becomes the keyframe (or a pair falls back to the previous
frame), and a still camera's motion stays within one estimate's error of the identity.

With ``exclude_foreground`` the stage observes the method's final mask (the pipeline
hands a registration with ``observe_foreground`` the mask of two frames before each
frame it registers, the same serial or overlapped): carried into the last frame by
their estimate and grown by ``foreground_margin``, it keeps corners off the movers
and drops the tracks whose place in the last frame it covers. Off by default: on the
real development set it moved no method's object F1 by more than 0.006
(benchmarks/results/archive.md, "Still cameras behind movers").

References
----------
Shi, J., Tomasi, C. (1994). Good features to track. CVPR.
Bouguet, J.-Y. (2000). Pyramidal implementation of the Lucas Kanade feature tracker.
Intel Corporation, Microprocessor Research Labs.
"""

from __future__ import annotations

from typing import ClassVar, Literal

import cv2
import numpy as np
from pydantic import Field

from spot_framework.generic.registration import MotionHistory, plausible
from spot_framework.stages import StageConfig
from spot_framework.types import BoolArray, FloatArray, ImageArray, Motion


class FlowConfig(StageConfig):
    history: int = Field(
        7, ge=1, le=63, description="earlier frames given a homography (>= the window's h - 1)"
    )
    mode: Literal["chain", "direct", "keyframe"] = Field(
        "keyframe",
        description="'keyframe': each frame against a keyframe (no drift while it stands); "
        "'chain': against the previous frame; 'direct': against every history frame",
    )
    keyframe_overlap: float = Field(
        0.8, gt=0, lt=1, description="keyframe mode: a new keyframe below this overlap"
    )
    keyframes: int = Field(
        8,
        ge=1,
        le=64,
        description="keyframe mode: keyframes kept; each frame is registered against the "
        "oldest it overlaps (a shaking camera returns to its first; 1: one keyframe)",
    )
    reanchor: int = Field(
        0, ge=0, le=1000, description="chain mode: register the oldest frame directly every N"
    )
    scale: float = Field(
        0.5, gt=0, le=1, description="corners and flow on the frame resized by this factor"
    )
    min_side: int = Field(
        256,
        ge=1,
        le=100_000,
        description="frames are reduced only where the reduced frame's shorter side keeps "
        "this many px (small frames are followed at full size)",
    )
    corners: int = Field(300, ge=8, le=10_000, description="Shi-Tomasi corners followed")
    quality: float = Field(
        0.01, gt=0, lt=1, description="corner quality, a fraction of the strongest's"
    )
    spread: float = Field(
        0.8,
        ge=0,
        le=4,
        description="least distance between corners, a fraction of the spacing of "
        "'corners' corners spread evenly over the frame (sqrt(area / corners))",
    )
    window: int = Field(21, ge=5, le=101, description="Lucas-Kanade window side, px")
    levels: int = Field(3, ge=0, le=8, description="pyramid levels above the reduced frame")
    ransac_threshold: float = Field(
        1.0, gt=0, le=100, description="RANSAC reprojection threshold, px of the full frame"
    )
    min_inliers: int = Field(8, ge=4, le=10_000, description="fewest RANSAC inliers accepted")
    model: Literal["homography", "affine"] = Field(
        "homography",
        description="the motion fitted to the followed corners: a homography (8 degrees of "
        "freedom), or an affine map (6), whose warps downstream are cheaper",
    )
    max_scale_change: float = Field(
        0.05,
        gt=0,
        lt=1,
        description="reject a homography scaling area by more than this fraction (0.05: a "
        "still camera's estimate that follows its movers is refused; chosen on the real "
        "development set, the scene family unchanged)",
    )
    exclude_foreground: bool = Field(
        False,
        description="corners are looked for and followed outside the method's foreground "
        "of two frames before (movers' corners are not the camera's motion; a mask over "
        "more than half the frame is not used). Off: on the real development set it "
        "changed no method's object F1 by more than 0.006 (benchmarks/results/archive.md)",
    )
    foreground_margin: int = Field(
        4, ge=0, le=256, description="the foreground grown by this many px of the full frame"
    )


MAX_FOREGROUND = 0.5
"""The largest share of a frame a mask may mark and still be kept out of the flow."""


class _Frame:
    """A frame reduced for the flow, and its corners when first asked for."""

    __slots__ = ("_corners", "_stage", "factor", "image", "mean")

    def __init__(self, image: ImageArray, stage: Flow, factor: float) -> None:
        self.image = image
        self.factor = factor  # full-frame px per reduced px
        self.mean = float(cv2.mean(image)[0])
        self._stage = stage
        self._corners: np.ndarray | None = None

    @property
    def corners(self) -> np.ndarray:
        if self._corners is None:
            self._corners = self._stage.find_corners(self.image)
        return self._corners


class Flow:
    """Registration by corners followed with pyramidal Lucas-Kanade, RANSAC homographies."""

    name: ClassVar[str] = "generic.flow"
    kind: ClassVar[str] = "registration"
    Config: ClassVar[type[FlowConfig]] = FlowConfig

    @classmethod
    def motion_lags_served(cls, config: FlowConfig) -> int:
        """Homographies are kept for the ``history`` earlier frames, no further."""
        return int(config.history)

    def __init__(self, config: FlowConfig | None = None) -> None:
        self.config = config or FlowConfig()
        self._criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)
        self.reset()

    def reset(self) -> None:
        self._motion: MotionHistory[_Frame] = MotionHistory.of(self.estimate, self.config)
        self._foreground: np.ndarray | None = None  # reduced, grown, uint8 0/1

    def observe_foreground(self, mask: BoolArray) -> None:
        """The final mask of the frame before the last one registered (the pipeline's
        ``FOREGROUND_LAG``), see ``exclude_foreground``: it is carried into the last
        frame by their estimate, so a shaking camera's mask lands on its movers."""
        c = self.config
        if not c.exclude_foreground:  # every frame of every flow method: nothing to do
            return
        to_last = self._motion.to_last(1)
        if to_last is None or mask.mean() > MAX_FOREGROUND or not mask.any():
            self._foreground = None
            return
        height, width = mask.shape[:2]
        scale = self.scale_for(width, height)
        grown: np.ndarray = mask.astype(np.uint8)
        if not np.allclose(to_last, np.eye(3), atol=1e-3):
            grown = cv2.warpPerspective(grown, to_last, (width, height), flags=cv2.INTER_NEAREST)
        if scale != 1:  # a reduced pixel is foreground where any of its pixels is
            size = (max(1, round(width * scale)), max(1, round(height * scale)))
            grown = (cv2.resize(grown * 255, size, interpolation=cv2.INTER_AREA) > 0).astype(
                np.uint8
            )
        radius = int(np.ceil(c.foreground_margin * scale))
        if radius:
            kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1,) * 2)
            grown = cv2.dilate(grown, kernel)
        self._foreground = grown

    def _background_of(self, image: ImageArray) -> ImageArray | None:
        """The mask of where corners may be (255) for a reduced frame, or None: all."""
        foreground = self._foreground
        if foreground is None or foreground.shape != image.shape[:2]:
            return None
        return np.where(foreground > 0, 0, 255).astype(np.uint8)

    @property
    def keyframes(self) -> int:
        """Keyframes chosen since the last reset (keyframe mode)."""
        return self._motion.keyframes

    def scale_for(self, width: int, height: int) -> float:
        """The factor a ``width`` x ``height`` frame is reduced by (1: not reduced)."""
        c = self.config
        return c.scale if min(width, height) * c.scale >= c.min_side else 1.0

    def reduce(self, image: ImageArray) -> ImageArray:
        """The frame the flow runs on: grey, resized by ``scale_for`` (area averaging)."""
        if image.ndim == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if image.dtype != np.uint8:
            image = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX, cv2.CV_8U)
        height, width = image.shape[:2]
        scale = self.scale_for(width, height)
        if scale == 1:
            return image
        size = (max(1, round(width * scale)), max(1, round(height * scale)))
        return cv2.resize(image, size, interpolation=cv2.INTER_AREA)

    def find_corners(self, image: ImageArray) -> np.ndarray:
        """Shi-Tomasi corners of a reduced frame, (K, 1, 2) float32 (K may be 0)."""
        c = self.config
        height, width = image.shape[:2]
        distance = c.spread * float(np.sqrt(width * height / c.corners))
        allowed = self._background_of(image)
        found = cv2.goodFeaturesToTrack(image, c.corners, c.quality, distance, mask=allowed)
        if allowed is not None and (found is None or len(found) < 2 * c.min_inliers):
            found = cv2.goodFeaturesToTrack(image, c.corners, c.quality, distance)  # all
        if found is None:
            return np.zeros((0, 1, 2), np.float32)
        return np.asarray(found, np.float32).reshape(-1, 1, 2)

    def estimate(
        self, earlier: _Frame, current: _Frame, guess: FloatArray | None = None
    ) -> FloatArray | None:
        """The homography mapping ``earlier``'s frame into ``current``'s, or None.

        The flow starts where ``guess`` (a homography of full-frame pixels) puts each
        corner, so only what changed since is searched for."""
        c = self.config
        source = earlier.corners
        if len(source) < c.min_inliers:
            return None
        # full-frame pixel centres from the reduced frame's: x = (x_r + 0.5) / s - 0.5
        factor = current.factor
        offset = 0.5 * factor - 0.5
        flags = 0
        start = None
        if guess is not None and not np.allclose(guess, np.eye(3)):
            full = source.reshape(-1, 2).astype(np.float64) * factor + offset
            moved = cv2.perspectiveTransform(full[None], guess)[0]
            start = ((moved - offset) / factor).astype(np.float32).reshape(-1, 1, 2)
            flags = cv2.OPTFLOW_USE_INITIAL_FLOW
        image = current.image
        gain = earlier.mean / current.mean if current.mean > 0 else 1.0
        if abs(gain - 1) > 0.01:  # the flow assumes constant brightness: match the means
            image = cv2.convertScaleAbs(image, alpha=gain)
        target, status, _ = cv2.calcOpticalFlowPyrLK(
            earlier.image,
            image,
            source,
            start,
            winSize=(c.window, c.window),
            maxLevel=c.levels,
            criteria=self._criteria,
            flags=flags,
        )
        followed = status.reshape(-1).astype(bool)
        foreground = self._foreground
        if foreground is not None and foreground.shape == image.shape[:2]:
            # a corner whose place in the last frame is in its (grown) foreground is on
            # a mover, or behind one
            height, width = foreground.shape
            places = source if start is None else start
            points = np.rint(places.reshape(-1, 2)).astype(np.int64)
            inside = (
                (points[:, 0] >= 0) & (points[:, 0] < width)
                & (points[:, 1] >= 0) & (points[:, 1] < height)
            )  # fmt: skip
            moving = np.zeros_like(followed)
            x, y = points[inside, 0], points[inside, 1]
            moving[inside] = foreground[y, x] > 0
            if int((followed & ~moving).sum()) >= 2 * c.min_inliers:
                followed &= ~moving
        if int(followed.sum()) < c.min_inliers:
            return None
        before = source.reshape(-1, 2)[followed] * factor + offset
        after = target.reshape(-1, 2)[followed] * factor + offset
        if c.model == "affine":  # 6 degrees of freedom; its warps take the affine path
            found, inliers = cv2.estimateAffine2D(
                before, after, method=cv2.RANSAC, ransacReprojThreshold=c.ransac_threshold
            )
            if found is not None:
                found = np.vstack([found, [0.0, 0.0, 1.0]])
        else:
            found, inliers = cv2.findHomography(before, after, cv2.RANSAC, c.ransac_threshold)
        if found is None or inliers is None or int(inliers.sum()) < c.min_inliers:
            return None
        homography = np.asarray(found, dtype=np.float64)
        return homography if plausible(homography, c.max_scale_change) else None

    def register(self, image: ImageArray) -> Motion:
        height, width = image.shape[:2]
        reduced = _Frame(self.reduce(image), self, 1.0 / self.scale_for(width, height))
        return self._motion.update(reduced, (width, height))
