"""``generic.components``: connected components to boxes."""

from __future__ import annotations

from typing import ClassVar, Literal

import cv2
import numpy as np
from pydantic import Field

from spot_framework.stages import StageConfig
from spot_framework.types import BoolArray, Detections


def components_to_boxes(
    mask: BoolArray,
    *,
    connectivity: int = 8,
    min_area: int = 1,
    max_size: float | None = None,
) -> Detections:
    """Bounding boxes of the connected components of a mask.

    Parameters
    ----------
    mask : ndarray, shape (H, W), bool
    connectivity : {4, 8}
    min_area : int
        Components with fewer pixels are dropped.
    max_size : float, optional
        Components wider or taller than this are dropped.
    """
    count, _, stats, _ = cv2.connectedComponentsWithStats(
        mask.astype(np.uint8), connectivity=connectivity
    )
    stats = stats[1:count]  # row 0 is the background
    keep = stats[:, cv2.CC_STAT_AREA] >= min_area
    if max_size is not None:
        keep &= (stats[:, cv2.CC_STAT_WIDTH] <= max_size) & (
            stats[:, cv2.CC_STAT_HEIGHT] <= max_size
        )
    stats = stats[keep].astype(np.float64)
    x, y = stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_TOP]
    w, h = stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]
    area = stats[:, cv2.CC_STAT_AREA].astype(np.float64)
    return Detections(np.stack([x, y, x + w, y + h], axis=1), area)


class ComponentsConfig(StageConfig):
    connectivity: Literal[4, 8] = Field(8, description="pixel connectivity of a blob")
    min_area: int = Field(1, ge=1, le=10**7, description="smallest blob kept, pixels")
    max_size: float | None = Field(
        None, gt=0, description="largest width or height kept, px (None: no limit)"
    )


class Components:
    """Connected components of the mask, as boxes (score: pixel count)."""

    name: ClassVar[str] = "generic.components"
    kind: ClassVar[str] = "regions"
    Config: ClassVar[type[ComponentsConfig]] = ComponentsConfig

    def __init__(self, config: ComponentsConfig | None = None) -> None:
        self.config = config or ComponentsConfig()

    def reset(self) -> None:
        """Nothing to forget."""

    def extract(self, mask: BoolArray) -> Detections:
        c = self.config
        return components_to_boxes(
            mask, connectivity=c.connectivity, min_area=c.min_area, max_size=c.max_size
        )
