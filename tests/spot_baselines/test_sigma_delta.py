"""Sigma-delta's saturating uint8 form equals the paper's equations in wide integers."""

from __future__ import annotations

import numpy as np
import pytest

from spot_framework import create_stage
from spot_framework.types import Motion


def paper_masks(frames, amplification, v_min, v_max):
    """Manzanera & Richefeu 2007, Algorithm 1, written literally in int32."""
    mean = variance = None
    masks = []
    for frame in frames:
        image = frame.astype(np.int32)
        if mean is None:
            mean = image.copy()
            variance = np.full(image.shape, v_min, np.int32)
        mean += np.sign(image - mean)
        difference = np.abs(image - mean)
        moved = difference != 0
        variance = np.where(
            moved, variance + np.sign(amplification * difference - variance), variance
        )
        variance = np.clip(variance, v_min, v_max)
        masks.append(difference > variance)
    return masks


@pytest.mark.parametrize(
    ("amplification", "v_min", "v_max"), [(4, 2, 255), (1, 1, 255), (32, 5, 60)]
)
def test_matches_the_papers_equations(amplification, v_min, v_max):
    rng = np.random.default_rng(7)
    base = rng.integers(0, 256, (48, 64))
    frames = [rng.integers(0, 256, (48, 64), dtype=np.uint8) for _ in range(3)]  # big jumps
    frames += [
        np.clip(base + rng.integers(-6, 7, base.shape), 0, 255).astype(np.uint8) for _ in range(25)
    ]
    frames[-1][10:20, 10:20] = 255  # a bright object at the end
    stage = create_stage(
        "background",
        "baseline.sigma_delta",
        amplification=amplification,
        v_min=v_min,
        v_max=v_max,
        warm_up=0,
    )
    ours = [stage.apply(frame, Motion()).mask for frame in frames]
    expected = paper_masks(frames, amplification, v_min, v_max)
    for index, (got, want) in enumerate(zip(ours, expected, strict=True)):
        assert np.array_equal(got, want), f"frame {index}"
    assert ours[-1][10:20, 10:20].mean() > 0.5


def test_variance_bounds_must_be_ordered():
    with pytest.raises(Exception, match="v_min"):
        create_stage("background", "baseline.sigma_delta", v_min=50, v_max=10)
