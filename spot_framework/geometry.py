"""Box geometry shared by stages and scoring: IoU, homography transforms."""

from __future__ import annotations

import numpy as np

from spot_framework.types import FloatArray


def iou_matrix(a: FloatArray, b: FloatArray) -> FloatArray:
    """Intersection over union of every pair of ``xyxy`` boxes.

    Parameters
    ----------
    a : ndarray, shape (N, 4)
    b : ndarray, shape (M, 4)

    Returns
    -------
    ndarray, shape (N, M), values in [0, 1]
        Zero-area boxes have IoU 0 with everything.
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    if a.shape[0] == 0 or b.shape[0] == 0:
        return np.zeros((a.shape[0], b.shape[0]))
    ix1 = np.maximum(a[:, None, 0], b[None, :, 0])
    iy1 = np.maximum(a[:, None, 1], b[None, :, 1])
    ix2 = np.minimum(a[:, None, 2], b[None, :, 2])
    iy2 = np.minimum(a[:, None, 3], b[None, :, 3])
    inter = np.clip(ix2 - ix1, 0, None) * np.clip(iy2 - iy1, 0, None)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a[:, None] + area_b[None, :] - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        iou = np.where(union > 0, inter / union, 0.0)
    return np.clip(iou, 0.0, 1.0)


def transform_points(homography: FloatArray, points: FloatArray) -> FloatArray:
    """Map (N, 2) points by a 3x3 homography, with the perspective divide."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    homogeneous = np.concatenate([points, np.ones((points.shape[0], 1))], axis=1)
    mapped = homogeneous @ np.asarray(homography, dtype=np.float64).T
    w = mapped[:, 2:3]
    w = np.where(np.abs(w) < 1e-12, 1e-12, w)
    result: FloatArray = mapped[:, :2] / w
    return result


def transform_boxes(homography: FloatArray, xyxy: FloatArray) -> FloatArray:
    """Map boxes by a homography: both corners, with the perspective divide.

    The result is re-ordered so that ``x1 <= x2`` and ``y1 <= y2``.
    """
    xyxy = np.asarray(xyxy, dtype=np.float64).reshape(-1, 4)
    if xyxy.shape[0] == 0:
        return xyxy.copy()
    corners = transform_points(homography, xyxy.reshape(-1, 2)).reshape(-1, 4)
    x = np.sort(corners[:, [0, 2]], axis=1)
    y = np.sort(corners[:, [1, 3]], axis=1)
    return np.stack([x[:, 0], y[:, 0], x[:, 1], y[:, 1]], axis=1)
