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
    return _iou(a[:, None, :], b[None, :, :], _area(a)[:, None], _area(b)[None, :])


def _area(boxes: FloatArray) -> FloatArray:
    area: FloatArray = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    return area


def _iou(a: FloatArray, b: FloatArray, area_a: FloatArray, area_b: FloatArray) -> FloatArray:
    """IoU of boxes ``a`` and ``b`` (broadcast against each other, ``(..., 4)``) whose
    areas are given; the one arithmetic of :func:`iou_matrix` and :func:`iou_pairs`."""
    ix1 = np.maximum(a[..., 0], b[..., 0])
    iy1 = np.maximum(a[..., 1], b[..., 1])
    ix2 = np.minimum(a[..., 2], b[..., 2])
    iy2 = np.minimum(a[..., 3], b[..., 3])
    inter = np.clip(ix2 - ix1, 0, None) * np.clip(iy2 - iy1, 0, None)
    union = area_a + area_b - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        iou = np.where(union > 0, inter / union, 0.0)
    clipped: FloatArray = np.clip(iou, 0.0, 1.0)
    return clipped


def iou_pairs(a: FloatArray, b: FloatArray) -> tuple[np.ndarray, np.ndarray, FloatArray]:
    """The pairs of ``xyxy`` boxes that overlap, and their IoU, without the N x M matrix.

    Returns ``(i, j, iou)``: every pair with ``iou_matrix(a, b)[i, j] > 0``, in
    row-major order (ascending ``i``, then ``j``), with the very values
    :func:`iou_matrix` gives (the same arithmetic, pair by pair). The boxes of ``b``
    are swept along x, by classes of width (powers of two): within a class sorted by
    the left edge, a box of ``a`` meets only those starting less than the class's
    widest before it, so the work follows the overlaps, not N x M, and one wide box
    does not widen every window.
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    nothing = np.zeros(0, np.int64)
    if a.shape[0] == 0 or b.shape[0] == 0:
        return nothing, nothing, np.zeros(0)
    width = b[:, 2] - b[:, 0]
    width_class = np.floor(np.log2(np.maximum(width, 0.0) + 1.0)).astype(np.int64)
    rows, cols = [], []
    for members in (np.flatnonzero(width_class == k) for k in np.unique(width_class)):
        order = members[np.argsort(b[members, 0], kind="stable")]
        left = b[order, 0]
        widest = float(width[members].max())
        # b[order[k]] can overlap a[i] only if a.x1 - widest <= its x1 < a.x2
        first = np.searchsorted(left, a[:, 0] - widest, side="left")
        last = np.searchsorted(left, a[:, 2], side="left")
        counts = np.maximum(last - first, 0)
        i = np.repeat(np.arange(a.shape[0]), counts)
        starts = np.repeat(first - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
        rows.append(i)
        cols.append(order[starts + np.arange(i.size)])
    i, j = np.concatenate(rows), np.concatenate(cols)
    if i.size == 0:
        return nothing, nothing, np.zeros(0)
    iou = _iou(a[i], b[j], _area(a)[i], _area(b)[j])
    keep = iou > 0
    i, j, iou = i[keep], j[keep], iou[keep]
    rank = np.lexsort((j, i))  # row-major, as np.nonzero of the matrix
    return i[rank], j[rank], iou[rank]


def is_identity(homography: FloatArray, atol: float = 1e-8) -> bool:
    """``np.allclose(homography, I, atol=atol)``, without its overhead on a 3x3 matrix."""
    eye = np.eye(3)
    return bool((np.abs(np.asarray(homography) - eye) <= atol + 1e-5 * eye).all())


def ordered_corners(boxes: FloatArray) -> FloatArray:
    """Boxes ``(..., 4)`` with their corners ordered: ``x1 <= x2``, ``y1 <= y2``."""
    x1, y1, x2, y2 = boxes[..., 0], boxes[..., 1], boxes[..., 2], boxes[..., 3]
    return np.stack(
        [np.minimum(x1, x2), np.minimum(y1, y2), np.maximum(x1, x2), np.maximum(y1, y2)],
        axis=-1,
    )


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
    return ordered_corners(transform_points(homography, xyxy.reshape(-1, 2)).reshape(-1, 4))


def affine_part(matrix: FloatArray) -> FloatArray | None:
    """The 2x3 affine map of a 3x3 ``matrix`` whose last row is exactly ``(0, 0, 1)``
    (an affine motion model's, and any product of such), else ``None``."""
    m = np.asarray(matrix, dtype=np.float64)
    if m[2, 0] == 0.0 and m[2, 1] == 0.0 and m[2, 2] == 1.0:
        part: FloatArray = m[:2]
        return part
    return None


def invert_map(matrix: FloatArray) -> FloatArray:
    """The inverse of a 3x3 map; an affine one's inverse is exactly affine again."""
    affine = affine_part(matrix)
    if affine is None:
        inverse: FloatArray = np.linalg.inv(np.asarray(matrix, dtype=np.float64))
        return inverse
    linear = np.linalg.inv(affine[:, :2])
    result = np.eye(3)
    result[:2, :2] = linear
    result[:2, 2] = -linear @ affine[:, 2]
    return result


def warp(
    image: np.ndarray,
    matrix: FloatArray,
    size: tuple[int, int],
    *,
    flags: int,
    border_mode: int | None = None,
    border_value: float = 0,
) -> np.ndarray:
    """``cv2.warpPerspective``, or ``cv2.warpAffine`` where ``matrix`` is affine (its last
    row exactly ``(0, 0, 1)``): the same map, about 1.7x faster at 1024 px, and the
    same pixels but for a few rounding ties (nearest) and float32's last bit."""
    import cv2

    mode = cv2.BORDER_CONSTANT if border_mode is None else border_mode
    affine = affine_part(matrix)
    if affine is not None:
        return np.asarray(
            cv2.warpAffine(
                image, affine, size, flags=flags, borderMode=mode, borderValue=border_value
            )
        )
    return np.asarray(
        cv2.warpPerspective(
            image,
            np.asarray(matrix, np.float64),
            size,
            flags=flags,
            borderMode=mode,
            borderValue=border_value,
        )
    )
