"""An example third-party plugin: a median-filter denoiser and a method that uses it."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import cv2
import numpy as np
from pydantic import Field, field_validator

from spot_framework import StageConfig, hookimpl


class MedianConfig(StageConfig):
    size: int = Field(3, ge=3, le=15, description="median window side, px (odd)")

    @field_validator("size")
    @classmethod
    def _odd(cls, value: int) -> int:
        if value % 2 == 0:
            raise ValueError("must be odd")
        return value


class Median:
    """Median-filter the mask: removes isolated pixels, keeps blob shapes."""

    name: ClassVar[str] = "example.median"
    kind: ClassVar[str] = "denoiser"
    Config: ClassVar[type[MedianConfig]] = MedianConfig

    def __init__(self, config: MedianConfig) -> None:
        self.config = config

    def reset(self) -> None:
        """A median filter keeps no state."""

    def denoise(self, mask: np.ndarray) -> np.ndarray:
        return cv2.medianBlur(mask.astype(np.uint8) * 255, self.config.size) > 127


@hookimpl
def spot_register_stages(registry):
    registry.add(Median)


@hookimpl
def spot_register_methods(registry):
    registry.add_file(Path(__file__).with_name("fd_median.toml"))
