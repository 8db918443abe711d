"""``baseline.frame_difference``: absolute difference with the frame ``k`` back."""

from __future__ import annotations

from collections import deque
from typing import ClassVar

import cv2
import numpy as np
from pydantic import Field

from spot_framework.generic.compensation import corner_shift, outline_mask
from spot_framework.stages import StageConfig
from spot_framework.types import Foreground, ImageArray, Motion


class FrameDifferenceConfig(StageConfig):
    k: int = Field(1, ge=1, le=100, description="compare with the frame this many steps back")
    threshold: int = Field(
        20, ge=0, le=254, description="grey-level difference above which a pixel moved"
    )
    compensate: bool = Field(
        False, description="warp the earlier frame into the current one (needs registration)"
    )
    still_below: float = Field(
        0.5,
        ge=0,
        le=100,
        description="compensation: motion moving no corner this many px is taken as none "
        "(the earlier frame is neither warped nor interpolated)",
    )


class FrameDifference:
    """Foreground where ``|I_t - I_{t-k}| > threshold`` (the classic two-frame difference).

    For a colour input the largest channel difference counts. The first ``k`` frames
    have nothing to compare with and are reported as not yet decided. With
    ``compensate``, the earlier frame is first warped into the current one by the
    registration stage's homography, and the border it leaves without data is masked;
    motion that moves no corner of the frame by ``still_below`` px is taken as none.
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
        height, width = image.shape[:2]
        valid = np.ones((height, width), bool)
        homography = motion.to_current(self.config.k) if len(motion) else np.eye(3)
        if self.config.compensate and corner_shift(homography, width, height) >= max(
            self.config.still_below, 1e-9
        ):
            earlier = cv2.warpPerspective(
                earlier, homography, (width, height), flags=cv2.INTER_LINEAR, borderValue=0
            )
            # no data outside the earlier frame's outline (a pixel of margin included)
            valid = outline_mask(homography, width, height).view(bool)
        difference = cv2.absdiff(image, earlier)
        if difference.ndim == 3:
            difference = difference.max(axis=2)
        return Foreground((difference > self.config.threshold) & valid, valid)


__all__ = ["FrameDifference", "FrameDifferenceConfig"]
