"""``baseline.vibe``: ViBe, our own vectorised implementation (Barnich & Van Droogenbroeck 2011).

Patent notice: ViBe is covered by patents of the University of Liege (among them
EP 2 015 252 and US 8,009,918). This implementation follows the published paper for
research and evaluation; check the patents before any commercial use.
"""

from __future__ import annotations

from typing import ClassVar

import cv2
import numpy as np
from pydantic import Field

from spot_framework.generic.compensation import CompensatedConfig, StatefulModel
from spot_framework.types import ImageArray

# the 8-neighbourhood, as (dy, dx)
_NEIGHBOURS = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)])


class VibeConfig(CompensatedConfig):
    samples: int = Field(20, ge=2, le=255, description="samples per pixel (paper N = 20)")
    radius: int = Field(20, ge=1, le=255, description="matching radius, grey levels (R = 20)")
    min_matches: int = Field(2, ge=1, le=255, description="matches to be background (#min = 2)")
    subsampling: int = Field(16, ge=1, le=1024, description="time subsampling factor (phi = 16)")
    seed: int = Field(0, ge=0, description="seed of the random tables")
    warm_up: int = Field(1, ge=0, le=10_000, description="frames before output (the paper: 1)")


class Vibe(StatefulModel):
    """ViBe: a set of past samples per pixel, conservative random update, spatial diffusion.

    A pixel is background when at least ``#min`` of its ``N`` samples lie within
    ``R`` of it. A background pixel replaces one of its own samples, chosen at
    random, with probability ``1 / phi``, and, independently with probability
    ``1 / phi``, one random sample of a random 8-neighbour (spatial diffusion).
    Foreground pixels never update (conservative). The model is initialised from the
    first frame, each sample from a random neighbour. Random numbers come from
    tables precomputed once from the seed and read at a random offset each frame.

    References
    ----------
    Barnich, O., Van Droogenbroeck, M. (2011). ViBe: A universal background
    subtraction algorithm for video sequences. IEEE Transactions on Image Processing
    20(6), 1709-1724.
    """

    name: ClassVar[str] = "baseline.vibe"
    Config: ClassVar[type[VibeConfig]] = VibeConfig
    _TABLE = 1 << 16

    def __init__(self, config: VibeConfig | None = None) -> None:
        self.config = config or VibeConfig()
        self.reset()

    def _create(self) -> None:
        c = self.config
        self._rng = np.random.default_rng(c.seed)
        self._samples: np.ndarray | None = None
        table = self._TABLE
        # precomputed random tables, read at a random offset per frame
        self._update_table = self._rng.integers(0, c.subsampling, table + 1) == 0
        self._neighbour_update_table = self._rng.integers(0, c.subsampling, table + 1) == 0
        self._sample_table = self._rng.integers(0, c.samples, table + 1).astype(np.uint8)
        self._neighbour_table = self._rng.integers(0, 8, table + 1).astype(np.uint8)

    def _window(self, table: np.ndarray, size: int) -> np.ndarray:
        """``size`` values of a table from a random offset (wrapping around)."""
        start = int(self._rng.integers(0, table.shape[0]))
        rotated = np.concatenate((table[start:], table[:start]))
        # np.resize repeats the table cyclically: table[(start + i) % len], no index array
        window: np.ndarray = rotated if size == rotated.size else np.resize(rotated, size)
        return window

    def _initialise(self, gray: np.ndarray) -> None:
        height, width = gray.shape
        padded = cv2.copyMakeBorder(gray, 1, 1, 1, 1, cv2.BORDER_REFLECT)
        pick = self._rng.integers(0, 8, (self.config.samples, height, width))
        dy, dx = _NEIGHBOURS[pick, 0], _NEIGHBOURS[pick, 1]
        ys, xs = np.mgrid[0:height, 0:width]
        self._samples = padded[ys[None] + 1 + dy, xs[None] + 1 + dx].astype(np.uint8)

    def _classify(self, image: ImageArray) -> np.ndarray:
        c = self.config
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if self._samples is None:
            self._initialise(gray)
        samples = self._samples
        assert samples is not None
        height, width = gray.shape
        # classification: count samples within R (|s - p| < R)
        matches = np.zeros((height, width), np.uint8)
        for sample in samples:
            matches += cv2.absdiff(sample, gray) < c.radius
        background = matches >= c.min_matches

        size = height * width
        flat_bg = background.reshape(-1)
        # conservative update of the pixel's own model, with probability 1/phi
        own = flat_bg & self._window(self._update_table, size)
        pixels = np.flatnonzero(own)
        which = self._window(self._sample_table, pixels.size)
        values = gray.reshape(-1)
        samples.reshape(c.samples, -1)[which, pixels] = values[pixels]
        # spatial diffusion: the value also enters a random neighbour's model
        spread = flat_bg & self._window(self._neighbour_update_table, size)
        pixels = np.flatnonzero(spread)
        offsets = _NEIGHBOURS[self._window(self._neighbour_table, pixels.size)]
        ys = np.clip(pixels // width + offsets[:, 0], 0, height - 1)
        xs = np.clip(pixels % width + offsets[:, 1], 0, width - 1)
        which = self._window(self._sample_table, pixels.size)
        samples.reshape(c.samples, -1)[which, ys * width + xs] = values[pixels]
        foreground: np.ndarray = ~background
        return foreground
