"""``spot.blur_gray``: Spot's preprocessor (thesis Algorithm 3)."""

from __future__ import annotations

from typing import ClassVar, Literal

import cv2
from pydantic import Field, model_validator

from spot_framework.generic.gray import to_gray
from spot_framework.stages import StageConfig
from spot_framework.types import ImageArray


class BlurGrayConfig(StageConfig):
    kp: int = Field(3, ge=1, le=31, description="blur kernel side, px (thesis k_p)")
    blur: Literal["box", "gaussian"] = Field(
        "box",
        description="'box': normalised box filter, as the authors' code; 'gaussian' needs odd kp",
    )

    @model_validator(mode="after")
    def _gaussian_is_odd(self) -> BlurGrayConfig:
        if self.blur == "gaussian" and self.kp % 2 == 0:
            raise ValueError(f"a Gaussian blur needs an odd kp, got {self.kp}")
        return self


class BlurGray:
    """Grayscale, then a ``kp`` x ``kp`` blur (thesis Algorithm 3).

    ``P_t <- convert_to_grayscale(F_t); P_t <- P_t * k_p``. The thesis's code uses a
    normalised box filter although its docstrings say Gaussian; both are offered.

    References
    ----------
    Crutchfield, C. L. (2023). Spot: detecting small moving objects ... UCSD thesis,
    Section 2.3.
    """

    name: ClassVar[str] = "spot.blur_gray"
    kind: ClassVar[str] = "preprocessor"
    Config: ClassVar[type[BlurGrayConfig]] = BlurGrayConfig

    def __init__(self, config: BlurGrayConfig | None = None) -> None:
        self.config = config or BlurGrayConfig()

    def reset(self) -> None:
        """Nothing to forget."""

    def preprocess(self, image: ImageArray) -> ImageArray:
        gray = to_gray(image)
        k = self.config.kp
        if k == 1:
            return gray
        if self.config.blur == "gaussian":
            return cv2.GaussianBlur(gray, (k, k), 0)
        return cv2.blur(gray, (k, k))
