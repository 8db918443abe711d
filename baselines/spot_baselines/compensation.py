"""Camera-motion compensation for background models with internal state.

A stateful model (MOG2, KNN, ViBe, sigma-delta) runs in a stabilised *reference*
frame: each new frame is warped into the reference with the registration stage's
homographies, the model classifies it there, and the mask is warped back. Pixels
the reference does not cover have no decision. When the overlap between the current
frame and the reference falls below ``min_overlap``, the model is re-anchored: it is
reset and the current frame becomes the new reference.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from spot_framework.types import Foreground, ImageArray, Motion


class Stabiliser:
    """Tracks the homography from the current frame into a fixed reference frame."""

    def __init__(self, *, min_overlap: float, on_reanchor: Callable[[], None]) -> None:
        self.min_overlap = min_overlap
        self.on_reanchor = on_reanchor
        self.to_reference: np.ndarray | None = None

    def reset(self) -> None:
        self.to_reference = None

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
        coverage = cv2.warpPerspective(
            np.ones((height, width), np.uint8),
            self.to_reference,
            (width, height),
            flags=cv2.INTER_NEAREST,
            borderValue=0,
        )
        if coverage.mean() < self.min_overlap:
            self.on_reanchor()
            self.to_reference = np.eye(3)
            coverage = np.ones((height, width), np.uint8)
        if np.allclose(self.to_reference, np.eye(3)):
            return Foreground(model(image), np.ones((height, width), bool))
        stabilised = cv2.warpPerspective(
            image,
            self.to_reference,
            (width, height),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )
        back = np.linalg.inv(self.to_reference)
        mask = cv2.warpPerspective(
            model(stabilised).astype(np.uint8),
            back,
            (width, height),
            flags=cv2.INTER_NEAREST,
            borderValue=0,
        )
        # where the reference had no data, the model saw replicated borders: no decision
        valid = cv2.warpPerspective(
            coverage, back, (width, height), flags=cv2.INTER_NEAREST, borderValue=0
        ).astype(bool)
        valid &= cv2.erode(valid.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        return Foreground(mask.astype(bool) & valid, valid)
