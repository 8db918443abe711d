from __future__ import annotations

import numpy as np
import pytest

from spot_framework.datasets.synthetic import textured_background


@pytest.fixture(scope="module")
def big_texture() -> np.ndarray:
    rng = np.random.default_rng(9)
    return np.clip(textured_background(220, 220, rng=rng, scale=3.0), 0, 255).astype(np.uint8)
