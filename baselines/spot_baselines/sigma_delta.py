"""``baseline.sigma_delta``: the Sigma-Delta background estimator (Manzanera & Richefeu 2007)."""

from __future__ import annotations

from typing import ClassVar

import cv2
import numpy as np
from pydantic import Field, model_validator

from spot_framework.generic.compensation import CompensatedConfig, StatefulModel
from spot_framework.types import ImageArray


class SigmaDeltaConfig(CompensatedConfig):
    amplification: int = Field(4, ge=1, le=32, description="N: variance amplification factor")
    v_min: int = Field(2, ge=1, le=255, description="smallest variance estimate")
    v_max: int = Field(255, ge=1, le=255, description="largest variance estimate")

    @model_validator(mode="after")
    def _ordered(self) -> SigmaDeltaConfig:
        if self.v_min > self.v_max:
            raise ValueError(f"v_min ({self.v_min}) must not exceed v_max ({self.v_max})")
        return self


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
        # uint8 throughout with OpenCV's saturating arithmetic: N D saturates at 255,
        # which never changes sgn(N D - V) because V <= v_max <= 255 is clamped anyway
        c = self.config
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if self._mean is None or self._variance is None:
            self._mean = np.array(gray, np.uint8)
            self._variance = np.full(gray.shape, c.v_min, np.uint8)
        mean, variance = self._mean, self._variance
        # M += sgn(I - M) (adding -1 saturates at 0 like a subtraction)
        cv2.add(mean, 1.0, dst=mean, mask=cv2.compare(gray, mean, cv2.CMP_GT))
        cv2.add(mean, -1.0, dst=mean, mask=cv2.compare(gray, mean, cv2.CMP_LT))
        difference = cv2.absdiff(gray, mean)
        amplified = cv2.multiply(difference, c.amplification)
        # where D != 0: V += sgn(N D - V)
        moved = cv2.threshold(difference, 0, 255, cv2.THRESH_BINARY)[1]  # D != 0
        up = cv2.bitwise_and(cv2.compare(amplified, variance, cv2.CMP_GT), moved)
        down = cv2.bitwise_and(cv2.compare(amplified, variance, cv2.CMP_LT), moved)
        cv2.add(variance, 1.0, dst=variance, mask=up)
        cv2.add(variance, -1.0, dst=variance, mask=down)
        np.clip(variance, c.v_min, c.v_max, out=variance)
        foreground: np.ndarray = difference > variance
        return foreground
