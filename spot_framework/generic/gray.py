"""``generic.gray``: colour to grey, as OpenCV does it."""

from __future__ import annotations

from typing import ClassVar

import cv2

from spot_framework.stages import EmptyConfig
from spot_framework.types import ImageArray


def to_gray(image: ImageArray) -> ImageArray:
    """BGR(A) or grey uint8 image to a (H, W) grey one (ITU-R BT.601 weights)."""
    if image.ndim == 2:
        return image
    if image.shape[2] == 1:
        return image[:, :, 0]
    code = cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY
    return cv2.cvtColor(image, code)


class Gray:
    """Convert a BGR frame to grey (a grey frame passes through)."""

    name: ClassVar[str] = "generic.gray"
    kind: ClassVar[str] = "preprocessor"
    Config: ClassVar[type[EmptyConfig]] = EmptyConfig

    def __init__(self, config: EmptyConfig | None = None) -> None:
        self.config = config or EmptyConfig()

    def reset(self) -> None:
        """Nothing to forget."""

    def preprocess(self, image: ImageArray) -> ImageArray:
        return to_gray(image)
