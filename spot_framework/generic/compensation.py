"""Camera-motion compensation for background models with internal state.

A stateful model (MOG2, KNN, ViBe, sigma-delta) runs in a stabilised *reference*
frame: each new frame is warped into the reference with the registration stage's
homographies, the model classifies it there, and the mask is warped back. Pixels
the reference does not cover have no decision. When the overlap between the current
frame and the reference falls below ``min_overlap``, the model is re-anchored: it is
reset and the current frame becomes the new reference.

:class:`StatefulModel` is that wrapper for any per-pixel model (warm-up, compensation,
re-anchoring), and :class:`CompensatedConfig` its config fields: a plugin's background
stage subclasses them (the baselines' MOG2, KNN, ViBe and sigma-delta do, and so do
BGSLibrary's algorithms in their plugin).
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from typing import Any, ClassVar

import cv2
import numpy as np
from pydantic import Field

from spot_framework.geometry import invert_map, transform_points, warp
from spot_framework.stages import StageConfig
from spot_framework.types import Foreground, ImageArray, Motion


class CompensatedConfig(StageConfig):
    """Fields shared by every stateful model: camera-motion compensation."""

    compensate: bool = Field(
        False, description="run the model in a stabilised reference frame (needs registration)"
    )
    min_overlap: float = Field(
        0.5, gt=0, le=1, description="re-anchor the reference when the overlap falls below this"
    )
    still_below: float = Field(
        0.5,
        ge=0,
        le=100,
        description="compensation: the camera is taken as still (frames not warped) until "
        "the frame has moved this many px from the reference",
    )
    warm_up: int = Field(
        10, ge=0, le=10_000, description="frames learned before any foreground is reported"
    )


class Stabiliser:
    """Tracks the homography from the current frame into a fixed reference frame."""

    def __init__(
        self, *, min_overlap: float, on_reanchor: Callable[[], None], still_below: float = 0.0
    ) -> None:
        self.min_overlap = min_overlap
        self.on_reanchor = on_reanchor
        self.still_below = still_below
        self.to_reference: np.ndarray | None = None
        self.moving = False  # the camera has moved by still_below since the reference

    def reset(self) -> None:
        self.to_reference = None
        self.moving = False

    def apply(
        self, image: ImageArray, motion: Motion, model: Callable[[ImageArray], np.ndarray]
    ) -> Foreground:
        """Run ``model`` (image -> bool mask) on ``image`` warped into the reference."""
        height, width = image.shape[:2]
        if self.to_reference is None:
            self.to_reference = np.eye(3)
        else:
            # H_{t->ref} = H_{t-1->ref} H_{t-1->t}^-1
            step = motion.previous_to_current
            self.to_reference = self.to_reference @ np.linalg.inv(step)
        corners = np.array([[0, 0], [width, 0], [width, height], [0, height]], np.float64)
        # the current frame's outline in the reference, and the reference's in the frame
        in_reference = transform_points(self.to_reference, corners)
        if _polygon_area(_clip_to_box(in_reference, width, height)) < (
            self.min_overlap * width * height
        ):
            self.on_reanchor()
            self.to_reference = np.eye(3)
            self.moving = False
        if not self.moving:
            self.moving = corner_shift(self.to_reference, width, height) >= max(
                self.still_below, 1e-9
            )
        if not self.moving:
            return Foreground(model(image), np.ones((height, width), bool))
        stabilised = warp(
            image,
            self.to_reference,
            (width, height),
            flags=cv2.INTER_LINEAR,
            border_mode=cv2.BORDER_REPLICATE,
        )
        back = invert_map(self.to_reference)
        mask = warp(
            np.ascontiguousarray(model(stabilised)).view(np.uint8),  # bool as 0/1, no copy
            back,
            (width, height),
            flags=cv2.INTER_NEAREST,
        )
        # pixels outside the reference's outline have no model: no decision there
        inside = outline_mask(back, width, height)
        valid: np.ndarray = inside.view(bool)
        np.bitwise_and(mask, inside, out=mask)  # no decision outside the outline
        return Foreground(mask.view(bool), valid)


class StatefulModel(abc.ABC):
    """Warm-up and optional motion compensation around a per-pixel model.

    Subclasses implement ``_create()`` (a fresh model) and ``_classify(image)``
    (update the model, return the bool foreground mask).
    """

    kind: ClassVar[str] = "background"
    config: Any

    @abc.abstractmethod
    def _create(self) -> None:
        """Build a fresh model (state forgotten)."""

    @abc.abstractmethod
    def _classify(self, image: ImageArray) -> np.ndarray:
        """Update the model with ``image``; return its bool foreground mask."""

    def reset(self) -> None:
        self._create()
        self._frames = 0
        self._stabiliser = Stabiliser(
            min_overlap=self.config.min_overlap,
            on_reanchor=self._reanchor,
            still_below=self.config.still_below,
        )

    def _reanchor(self) -> None:
        self._create()
        self._frames = 0

    def apply(self, image: ImageArray, motion: Motion) -> Foreground:
        if self.config.compensate:
            foreground = self._stabiliser.apply(image, motion, self._classify)
        else:
            foreground = Foreground.from_mask(self._classify(image))
        self._frames += 1
        if self._frames <= self.config.warm_up:
            return Foreground.empty(*image.shape[:2])
        return foreground


def corner_shift(homography: np.ndarray, width: int, height: int) -> float:
    """The largest displacement, px, of a ``width`` x ``height`` frame's corners under
    ``homography`` (along either axis)."""
    corners = np.array([[0, 0], [width, 0], [width, height], [0, height]], np.float64)
    return float(np.abs(transform_points(homography, corners) - corners).max())


def outline_mask(homography: np.ndarray, width: int, height: int) -> np.ndarray:
    """1 inside the image of a ``width`` x ``height`` frame under ``homography``, else 0.

    The outline is pulled in by 1.5 px, where interpolation mixed in pixels from
    outside the frame. Filling a polygon is much cheaper than warping a mask of ones.
    """
    corners = np.array([[0, 0], [width, 0], [width, height], [0, height]], np.float64)
    outline = transform_points(homography, corners)
    offset = outline - outline.mean(axis=0)
    length = np.maximum(np.linalg.norm(offset, axis=1, keepdims=True), 1e-9)
    outline = outline - offset / length * 1.5 * np.sqrt(2)
    inside = np.zeros((height, width), np.uint8)
    cv2.fillConvexPoly(inside, np.round(outline).astype(np.int32), 1)
    return inside


def _clip_to_box(polygon: np.ndarray, width: int, height: int) -> np.ndarray:
    """Sutherland-Hodgman clipping of a polygon to the frame rectangle."""
    points = [tuple(p) for p in polygon]
    for axis, limit, keep_below in (
        (0, 0.0, False),
        (0, float(width), True),
        (1, 0.0, False),
        (1, float(height), True),
    ):
        clipped = []
        for i, current in enumerate(points):
            previous = points[i - 1]
            inside_now = current[axis] <= limit if keep_below else current[axis] >= limit
            inside_before = previous[axis] <= limit if keep_below else previous[axis] >= limit
            if inside_now != inside_before:
                t = (limit - previous[axis]) / (current[axis] - previous[axis])
                clipped.append(
                    tuple(previous[k] + t * (current[k] - previous[k]) for k in range(2))
                )
            if inside_now:
                clipped.append(current)
        points = clipped
        if not points:
            return np.zeros((0, 2))
    return np.array(points)


def _polygon_area(polygon: np.ndarray) -> float:
    if len(polygon) < 3:
        return 0.0
    x, y = polygon[:, 0], polygon[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2)
