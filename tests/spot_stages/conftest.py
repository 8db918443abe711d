from __future__ import annotations

import numpy as np
import pytest

from spot_framework.datasets.synthetic import textured_background


@pytest.fixture
def texture() -> np.ndarray:
    """A 256x256 featureful uint8 texture (smooth blobs plus fine detail)."""
    rng = np.random.default_rng(7)
    return np.clip(textured_background(256, 256, rng=rng, scale=3.0), 0, 255).astype(np.uint8)
