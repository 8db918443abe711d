"""``generic.morphology``: opening and closing of a mask."""

from __future__ import annotations

from typing import ClassVar, Literal

import cv2
import numpy as np
from pydantic import Field, field_validator

from spot_framework.stages import StageConfig
from spot_framework.types import BoolArray

_SHAPES = {"rect": cv2.MORPH_RECT, "ellipse": cv2.MORPH_ELLIPSE, "cross": cv2.MORPH_CROSS}


Operation = Literal["open", "close", "dilate", "erode"]


def _open_close() -> list[Operation]:
    return ["open", "close"]


class MorphologyConfig(StageConfig):
    operations: list[Operation] = Field(
        default_factory=_open_close,
        description="operations applied in order",
    )
    kernel: int = Field(3, ge=1, le=51, description="kernel side, px (odd)")
    shape: Literal["rect", "ellipse", "cross"] = Field("rect", description="kernel shape")

    @field_validator("kernel")
    @classmethod
    def _odd(cls, value: int) -> int:
        if value % 2 == 0:
            raise ValueError("must be odd so that the kernel has a centre")
        return value


def structuring_element(size: int, shape: str = "rect") -> np.ndarray:
    """A ``size`` x ``size`` uint8 kernel of the given shape."""
    return cv2.getStructuringElement(_SHAPES[shape], (size, size))


class Morphology:
    """Morphological operations on the mask (default: open, then close)."""

    name: ClassVar[str] = "generic.morphology"
    kind: ClassVar[str] = "denoiser"
    Config: ClassVar[type[MorphologyConfig]] = MorphologyConfig
    _ops: ClassVar[dict[str, int]] = {
        "open": cv2.MORPH_OPEN,
        "close": cv2.MORPH_CLOSE,
        "dilate": cv2.MORPH_DILATE,
        "erode": cv2.MORPH_ERODE,
    }

    def __init__(self, config: MorphologyConfig | None = None) -> None:
        self.config = config or MorphologyConfig()
        self._kernel = structuring_element(self.config.kernel, self.config.shape)

    def reset(self) -> None:
        """Nothing to forget."""

    def denoise(self, mask: BoolArray) -> BoolArray:
        image = mask.astype(np.uint8)
        for operation in self.config.operations:
            image = np.asarray(cv2.morphologyEx(image, self._ops[operation], self._kernel))
        return image.astype(bool)
