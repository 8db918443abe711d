"""The sparse overlaps equal the IoU matrix's non-zero entries, value for value."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from spot_framework.geometry import iou_matrix, iou_pairs


def _boxes(rng: np.random.Generator, count: int, widest: int, fractional: bool) -> np.ndarray:
    corner = rng.integers(0, 40, (count, 2)).astype(float)
    if fractional:
        corner += rng.random((count, 2))
    size = rng.integers(0, widest, (count, 2)).astype(float)  # zero-area boxes too
    return np.concatenate([corner, corner + size], axis=1)


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    sizes=st.tuples(st.integers(0, 50), st.integers(0, 50)),
    fractional=st.booleans(),
    one_wide=st.booleans(),
)
def test_iou_pairs_are_the_matrix_entries_above_zero(seed, sizes, fractional, one_wide):
    rng = np.random.default_rng(seed)
    a = _boxes(rng, sizes[0], 8, fractional)
    b = _boxes(rng, sizes[1], 12, fractional)
    if one_wide and len(b):
        b[0, 2] = b[0, 0] + 60  # one box across the scene: its own width class
    matrix = iou_matrix(a, b)
    rows, cols = np.nonzero(matrix > 0)
    i, j, iou = iou_pairs(a, b)
    assert np.array_equal(i, rows) and np.array_equal(j, cols)
    assert np.array_equal(iou, matrix[rows, cols])  # bit for bit: the same arithmetic


def test_an_affine_map_is_warped_as_warp_perspective_warps_it():
    import cv2

    from spot_framework.geometry import affine_part, invert_map, warp

    rng = np.random.default_rng(5)
    image = (rng.random((96, 128)) * 255).astype(np.uint8)
    affine = np.array([[1.002, 0.01, 2.3], [-0.008, 0.997, -1.6], [0.0, 0.0, 1.0]])
    perspective = affine + np.array([[0, 0, 0], [0, 0, 0], [1e-6, 0, 0]])
    for matrix in (affine, perspective):
        expected = cv2.warpPerspective(image, matrix, (128, 96), flags=cv2.INTER_LINEAR)
        np.testing.assert_array_equal(
            warp(image, matrix, (128, 96), flags=cv2.INTER_LINEAR), expected
        )
    assert affine_part(perspective) is None and affine_part(affine) is not None
    inverse = invert_map(affine)
    assert affine_part(inverse) is not None  # exactly affine again
    np.testing.assert_allclose(inverse @ affine, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(invert_map(perspective), np.linalg.inv(perspective))
