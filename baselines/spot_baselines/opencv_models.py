"""``opencv.mog2`` and ``opencv.knn``: OpenCV's adaptive background subtractors.

References
----------
Zivkovic, Z. (2004). Improved adaptive Gaussian mixture model for background
subtraction. ICPR. Zivkovic, Z., van der Heijden, F. (2006). Efficient adaptive
density estimation per image pixel for the task of background subtraction. Pattern
Recognition Letters 27(7).
"""

from __future__ import annotations

from typing import Any, ClassVar

import cv2
import numpy as np
from pydantic import Field

from spot_framework.generic.compensation import CompensatedConfig, StatefulModel
from spot_framework.types import ImageArray


class Mog2Config(CompensatedConfig):
    history: int = Field(500, ge=1, le=100_000, description="frames the model remembers")
    var_threshold: float = Field(
        16.0, gt=0, le=10_000, description="squared Mahalanobis distance for a background match"
    )
    detect_shadows: bool = Field(False, description="mark shadows (then excluded from the mask)")
    learning_rate: float = Field(
        -1.0, ge=-1, le=1, description="-1: automatic (1/history); 0: frozen model"
    )


class KnnConfig(CompensatedConfig):
    history: int = Field(500, ge=1, le=100_000, description="frames the model remembers")
    dist2_threshold: float = Field(
        400.0, gt=0, le=1e6, description="squared distance for a sample to match"
    )
    detect_shadows: bool = Field(False, description="mark shadows (then excluded from the mask)")
    learning_rate: float = Field(
        -1.0, ge=-1, le=1, description="-1: automatic (1/history); 0: frozen model"
    )
    seed: int = Field(
        0, ge=0, le=2**31 - 1, description="seed of the model's random sample replacement"
    )


class _OpenCvSubtractor(StatefulModel):
    _model: Any

    def _classify(self, image: ImageArray) -> np.ndarray:
        labels = self._model.apply(image, learningRate=self.config.learning_rate)
        mask: np.ndarray = np.asarray(labels) == 255  # 127 marks shadows
        return mask


class Mog2(_OpenCvSubtractor):
    """OpenCV's MOG2: an adaptive Gaussian mixture per pixel (Zivkovic 2004, 2006)."""

    name: ClassVar[str] = "opencv.mog2"
    Config: ClassVar[type[Mog2Config]] = Mog2Config

    def __init__(self, config: Mog2Config | None = None) -> None:
        self.config = config or Mog2Config()
        self.reset()

    def _create(self) -> None:
        c = self.config
        self._model = cv2.createBackgroundSubtractorMOG2(
            history=c.history, varThreshold=c.var_threshold, detectShadows=c.detect_shadows
        )


class Knn(_OpenCvSubtractor):
    """OpenCV's KNN subtractor: per-pixel sample sets (Zivkovic & van der Heijden 2006)."""

    name: ClassVar[str] = "opencv.knn"
    Config: ClassVar[type[KnnConfig]] = KnnConfig

    def __init__(self, config: KnnConfig | None = None) -> None:
        self.config = config or KnnConfig()
        self.reset()

    def _create(self) -> None:
        c = self.config
        self._model = cv2.createBackgroundSubtractorKNN(
            history=c.history, dist2Threshold=c.dist2_threshold, detectShadows=c.detect_shadows
        )
        self._updates = 0

    def _classify(self, image: ImageArray) -> np.ndarray:
        # KNN replaces samples at random from OpenCV's one global generator: seeded
        # before each frame from this model's own count, a cell's counts depend on its
        # config and frames only, not on what ran before it in the process
        cv2.setRNGSeed((self.config.seed * 1_000_003 + self._updates) % 2**31)
        self._updates += 1
        return super()._classify(image)
