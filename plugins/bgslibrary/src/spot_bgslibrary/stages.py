"""BGSLibrary's algorithms as ``background`` stages (``bgslibrary.<name>``).

Each stage runs its algorithm in a :class:`~spot_bgslibrary.client.Worker` process,
started at the sequence's first frame and ended at ``reset()``, so every sequence (and
every re-anchoring of a compensated model) starts from a fresh algorithm. Frames are
checked and converted before they reach it: grey, one-channel and BGRA frames become
3-channel BGR (several algorithms crash the process on anything else), and a frame of
another size than the sequence's first is refused (ViBe and Sigma-Delta crash on one).
The first frame of a model only initialises it: its mask is empty.
"""

from __future__ import annotations

from typing import ClassVar

import cv2
import numpy as np

from spot_bgslibrary import algorithms as alg
from spot_bgslibrary.client import BgsLibraryError, Worker
from spot_framework.generic.compensation import StatefulModel
from spot_framework.types import ImageArray


def as_bgr(image: ImageArray, stage: str) -> np.ndarray:
    """``image`` as a contiguous (H, W, 3) uint8 array, or an error naming ``stage``."""
    if image.dtype != np.uint8:
        raise BgsLibraryError(
            f"{stage} takes 8-bit frames, got {image.dtype}: put a preprocessor that "
            "gives uint8 images before it (generic.identity or generic.gray)"
        )
    if image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 1):
        return cv2.cvtColor(image.reshape(image.shape[:2]), cv2.COLOR_GRAY2BGR)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    if image.ndim == 3 and image.shape[2] == 3:
        return np.ascontiguousarray(image)
    raise BgsLibraryError(
        f"{stage} takes grey, BGR or BGRA frames, got an array of shape {image.shape}"
    )


class BgsBackground(StatefulModel):
    """Base of every BGSLibrary stage: subclasses name the pybgs ``algorithm``."""

    kind: ClassVar[str] = "background"
    name: ClassVar[str]
    algorithm: ClassVar[str]
    Config: ClassVar[type[alg.BgsConfig]]
    config: alg.BgsConfig

    def __init__(self, config: alg.BgsConfig | None = None) -> None:
        self.config = config or self.Config()
        self._worker: Worker | None = None
        self.reset()

    def _create(self) -> None:
        if self._worker is not None:
            self._worker.close()
        self._worker = None
        self._size: tuple[int, ...] | None = None

    def _classify(self, image: ImageArray) -> np.ndarray:
        frame = as_bgr(image, self.name)
        if self._size is None:
            self._size = frame.shape
        elif frame.shape != self._size:
            raise BgsLibraryError(
                f"{self.name}: a frame of {frame.shape[1]}x{frame.shape[0]} after "
                f"{self._size[1]}x{self._size[0]} ones; BGSLibrary's algorithms take one "
                "size per sequence"
            )
        worker = self._worker
        if worker is None:
            worker = self._worker = Worker(self.algorithm, alg.xml_text(self.config))
        mask = worker.apply(frame)
        if worker.frames == 1:  # the first frame initialises the model; no mask comes back
            mask[:] = False  # (BGSLibrary's SigmaDelta returns uninitialised memory, PBAS 255)
        return mask


class Subsense(BgsBackground):
    """SuBSENSE (St-Charles et al. 2015): colour and LBSP samples, pixel-wise feedback."""

    name: ClassVar[str] = "bgslibrary.subsense"
    algorithm: ClassVar[str] = "SuBSENSE"
    Config: ClassVar[type[alg.SubsenseConfig]] = alg.SubsenseConfig


class Pawcs(BgsBackground):
    """PAWCS (St-Charles et al. 2016): a word-consensus model of colour and LBSP."""

    name: ClassVar[str] = "bgslibrary.pawcs"
    algorithm: ClassVar[str] = "PAWCS"
    Config: ClassVar[type[alg.PawcsConfig]] = alg.PawcsConfig


class Lobster(BgsBackground):
    """LOBSTER (St-Charles & Bilodeau 2014): ViBe-like samples of colour and LBSP."""

    name: ClassVar[str] = "bgslibrary.lobster"
    algorithm: ClassVar[str] = "LOBSTER"
    Config: ClassVar[type[alg.LobsterConfig]] = alg.LobsterConfig


class Pbas(BgsBackground):
    """PBAS (Hofmann et al. 2012): samples with per-pixel adaptive thresholds and rates."""

    name: ClassVar[str] = "bgslibrary.pbas"
    algorithm: ClassVar[str] = "PixelBasedAdaptiveSegmenter"
    Config: ClassVar[type[alg.PbasConfig]] = alg.PbasConfig


class Vibe(BgsBackground):
    """BGSLibrary's ViBe (Barnich & Van Droogenbroeck 2011), in colour."""

    name: ClassVar[str] = "bgslibrary.vibe"
    algorithm: ClassVar[str] = "ViBe"
    Config: ClassVar[type[alg.VibeConfig]] = alg.VibeConfig


class Asbl(BgsBackground):
    """Adaptive selective background learning: a running mean updated where background."""

    name: ClassVar[str] = "bgslibrary.asbl"
    algorithm: ClassVar[str] = "AdaptiveSelectiveBackgroundLearning"
    Config: ClassVar[type[alg.AsblConfig]] = alg.AsblConfig


class TwoPoints(BgsBackground):
    """Two-points (Van Droogenbroeck & Barnich 2014): ViBe's variant with two samples."""

    name: ClassVar[str] = "bgslibrary.two_points"
    algorithm: ClassVar[str] = "TwoPoints"
    Config: ClassVar[type[alg.TwoPointsConfig]] = alg.TwoPointsConfig


class SigmaDelta(BgsBackground):
    """BGSLibrary's Sigma-Delta (Manzanera & Richefeu 2007), in colour."""

    name: ClassVar[str] = "bgslibrary.sigma_delta"
    algorithm: ClassVar[str] = "SigmaDelta"
    Config: ClassVar[type[alg.SigmaDeltaConfig]] = alg.SigmaDeltaConfig


STAGES: tuple[type[BgsBackground], ...] = (
    Subsense,
    Pawcs,
    Lobster,
    Pbas,
    Vibe,
    Asbl,
    TwoPoints,
    SigmaDelta,
)
