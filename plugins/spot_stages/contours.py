"""``spot.contours``: outer contours to upright boxes (thesis Algorithm 5)."""

from __future__ import annotations

from typing import ClassVar

import cv2
import numpy as np
from pydantic import Field

from spot_framework.stages import StageConfig
from spot_framework.types import BoolArray, Detections


class ContoursConfig(StageConfig):
    min_area: int = Field(1, ge=1, le=10**7, description="smallest box area kept, px^2")
    max_size: float | None = Field(
        None, gt=0, description="largest box width or height kept, px (None: no limit)"
    )


class Contours:
    """Outer contours (Suzuki & Abe 1985) and their upright bounding rectangles.

    ``C_t <- find_contours(A'_t); R_t <- bounding_rect(C_t)`` with ``RETR_EXTERNAL``:
    holes and nested contours give no boxes of their own.
    """

    name: ClassVar[str] = "spot.contours"
    kind: ClassVar[str] = "regions"
    Config: ClassVar[type[ContoursConfig]] = ContoursConfig

    def __init__(self, config: ContoursConfig | None = None) -> None:
        self.config = config or ContoursConfig()

    def reset(self) -> None:
        """Nothing to forget."""

    def extract(self, mask: BoolArray) -> Detections:
        if not mask.any():
            return Detections.empty()
        pixels = mask.view(np.uint8) if mask.dtype == bool else mask.astype(np.uint8)
        contours, _ = cv2.findContours(pixels, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        if not contours:
            return Detections.empty()
        rects = np.array([cv2.boundingRect(c) for c in contours], dtype=np.float64)
        x, y, w, h = rects.T
        keep = w * h >= self.config.min_area
        if self.config.max_size is not None:
            keep &= (w <= self.config.max_size) & (h <= self.config.max_size)
        boxes = np.stack([x, y, x + w, y + h], axis=1)[keep]
        order = np.lexsort(boxes.T[::-1])  # a stable order, whatever OpenCV returns
        return Detections(boxes[order])
