"""``baseline.sigma_delta``: the Sigma-Delta background estimator (Manzanera & Richefeu 2007)."""

from __future__ import annotations

from typing import ClassVar

import cv2
import numpy as np
from pydantic import Field

from spot_baselines.opencv_models import CompensatedConfig, StatefulModel
from spot_framework.types import ImageArray


class SigmaDeltaConfig(CompensatedConfig):
    amplification: int = Field(4, ge=1, le=32, description="N: variance amplification factor")
    v_min: int = Field(2, ge=1, le=255, description="smallest variance estimate")
    v_max: int = Field(255, ge=1, le=255, description="largest variance estimate")


class SigmaDelta(StatefulModel):
    """Sigma-Delta: background and variance follow the image by +-1 per frame.

    ``M_t = M_{t-1} + sgn(I_t - M_{t-1})``; ``D_t = |I_t - M_t|``; where ``D_t != 0``,
    ``V_t = V_{t-1} + sgn(N D_t - V_{t-1})``, clamped to ``[v_min, v_max]``; the pixel
    is foreground when ``D_t > V_t``.

    References
    ----------
    Manzanera, A., Richefeu, J. C. (2007). A new motion detection algorithm based on
    Sigma-Delta background estimation. Pattern Recognition Letters 28(3), 320-328.
    """

    name: ClassVar[str] = "baseline.sigma_delta"
    Config: ClassVar[type[SigmaDeltaConfig]] = SigmaDeltaConfig

    def __init__(self, config: SigmaDeltaConfig | None = None) -> None:
        self.config = config or SigmaDeltaConfig()
        self.reset()

    def _create(self) -> None:
        self._mean: np.ndarray | None = None
        self._variance: np.ndarray | None = None

    def _classify(self, image: ImageArray) -> np.ndarray:
        c = self.config
        gray = (image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)).astype(
            np.int16
        )
        if self._mean is None or self._variance is None:
            self._mean = gray.copy()
            self._variance = np.full(gray.shape, c.v_min, np.int16)
        self._mean += np.sign(gray - self._mean).astype(np.int16)
        difference = np.abs(gray - self._mean)
        moved = difference != 0
        step = np.sign(c.amplification * difference - self._variance).astype(np.int16)
        self._variance = np.clip(
            np.where(moved, self._variance + step, self._variance), c.v_min, c.v_max
        ).astype(np.int16)
        foreground: np.ndarray = difference > self._variance
        return foreground
