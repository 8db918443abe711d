from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np
import pytest

from spot_framework.datasets.synthetic import textured_background
from spot_framework.types import Detections, Motion


@pytest.fixture
def texture() -> np.ndarray:
    """A 256x256 featureful uint8 texture (smooth blobs plus fine detail)."""
    rng = np.random.default_rng(7)
    return np.clip(textured_background(256, 256, rng=rng, scale=3.0), 0, 255).astype(np.uint8)


def _clutter(rng: np.random.Generator, count: int) -> np.ndarray:
    """Boxes of integer corners, many touching or overlapping, with ties of IoU."""
    corner = rng.integers(0, 60, (count, 2)).astype(float)
    size = rng.integers(1, 6, (count, 2)).astype(float)
    return np.concatenate([corner, corner + size], axis=1)


def _tracked(associator: object, frames: Iterable[np.ndarray]) -> list[tuple[list, list]]:
    """An associator's tracks (boxes and ids) on each frame, the camera shifting a
    fraction of a pixel each frame."""
    shift = np.array([[1, 0, 0.4], [0, 1, -0.3], [0, 0, 1]])
    motion = Motion(shift[None], np.array([True]))
    out = []
    for boxes in frames:
        tracks = associator.associate(Detections(boxes), motion)  # type: ignore[attr-defined]
        out.append((tracks.xyxy.tolist(), tracks.ids.tolist()))
    return out


@pytest.fixture
def clutter() -> Callable[[int, int], list[np.ndarray]]:
    """``clutter(seed, most)``: 25 frames of up to ``most`` crowded boxes each."""

    def frames(seed: int, most: int) -> list[np.ndarray]:
        rng = np.random.default_rng(seed)
        return [_clutter(rng, int(rng.integers(0, most))) for _ in range(25)]

    return frames


@pytest.fixture
def tracked() -> Callable[[object, Iterable[np.ndarray]], list[tuple[list, list]]]:
    """``tracked(associator, frames)``: its tracks on each frame (see ``_tracked``)."""
    return _tracked
