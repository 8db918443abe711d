"""``baseline.frame_difference``: absolute difference with the frame ``k`` back."""

from __future__ import annotations

from collections import deque
from typing import ClassVar

import cv2
from pydantic import Field

from spot_framework.stages import StageConfig
from spot_framework.types import Foreground, ImageArray, Motion


class FrameDifferenceConfig(StageConfig):
    k: int = Field(1, ge=1, le=100, description="compare with the frame this many steps back")
    threshold: int = Field(
        20, ge=0, le=254, description="grey-level difference above which a pixel moved"
    )


class FrameDifference:
    """Foreground where ``|I_t - I_{t-k}| > threshold`` (the classic two-frame difference).

    For a colour input the largest channel difference counts. The first ``k`` frames
    have nothing to compare with and are reported as not yet decided.
    """

    name: ClassVar[str] = "baseline.frame_difference"
    kind: ClassVar[str] = "background"
    Config: ClassVar[type[FrameDifferenceConfig]] = FrameDifferenceConfig

    def __init__(self, config: FrameDifferenceConfig | None = None) -> None:
        self.config = config or FrameDifferenceConfig()
        self._history: deque[ImageArray] = deque(maxlen=self.config.k)

    def reset(self) -> None:
        self._history.clear()

    def apply(self, image: ImageArray, motion: Motion) -> Foreground:
        if len(self._history) < self.config.k:
            self._history.append(image)
            return Foreground.empty(image.shape[0], image.shape[1])
        earlier = self._history[0]
        self._history.append(image)
        difference = cv2.absdiff(image, earlier)
        if difference.ndim == 3:
            difference = difference.max(axis=2)
        return Foreground.from_mask(difference > self.config.threshold)


__all__ = ["FrameDifference", "FrameDifferenceConfig"]
