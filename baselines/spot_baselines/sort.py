"""``baseline.sort``: SORT, Simple Online and Realtime Tracking (Bewley et al. 2016).

A constant-velocity Kalman filter per track on ``[u, v, s, r]`` (centre, area, aspect
ratio), vectorised over all tracks; detections are assigned to predicted boxes with
the Hungarian algorithm (``scipy.optimize.linear_sum_assignment``) on IoU.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import Field

from spot_framework.geometry import iou_matrix, transform_points
from spot_framework.stages import StageConfig
from spot_framework.types import Detections, FloatArray, Motion, Tracks

# x = [u, v, s, r, u', v', s']; z = [u, v, s, r]
F = np.eye(7)
F[0, 4] = F[1, 5] = F[2, 6] = 1.0
H = np.eye(4, 7)
R = np.diag([1.0, 1.0, 10.0, 10.0])
Q = np.diag([1.0, 1.0, 1.0, 1.0, 0.01, 0.01, 0.0001])
P0 = np.diag([10.0, 10.0, 10.0, 10.0, 1e4, 1e4, 1e4])


def to_z(xyxy: FloatArray) -> FloatArray:
    """Boxes to measurements ``[u, v, s, r]``, shape (N, 4)."""
    w = xyxy[:, 2] - xyxy[:, 0]
    h = xyxy[:, 3] - xyxy[:, 1]
    return np.stack(
        [xyxy[:, 0] + w / 2, xyxy[:, 1] + h / 2, w * h, w / np.maximum(h, 1e-6)], axis=1
    )


def to_xyxy(x: FloatArray) -> FloatArray:
    """States (or measurements) to boxes, shape (N, 4)."""
    s = np.maximum(x[:, 2], 1e-6)
    r = np.maximum(x[:, 3], 1e-6)
    w = np.sqrt(s * r)
    h = s / w
    return np.stack([x[:, 0] - w / 2, x[:, 1] - h / 2, x[:, 0] + w / 2, x[:, 1] + h / 2], axis=1)


class SortConfig(StageConfig):
    min_iou: float = Field(
        0.1, gt=0, le=1, description="smallest IoU of an assignment (SORT: 0.3; tiny objects: less)"
    )
    max_age: int = Field(3, ge=0, le=1000, description="frames a track may go unmatched")
    min_hits: int = Field(3, ge=1, le=1000, description="matched frames before a track is reported")
    compensate: bool = Field(True, description="move predicted boxes by the camera motion")


class Sort:
    """SORT: Kalman-predicted boxes, Hungarian assignment on IoU, min hits and max age.

    References
    ----------
    Bewley, A., Ge, Z., Ott, L., Ramos, F., Upcroft, B. (2016). Simple online and
    realtime tracking. ICIP.
    """

    name: ClassVar[str] = "baseline.sort"
    kind: ClassVar[str] = "associator"
    Config: ClassVar[type[SortConfig]] = SortConfig

    def __init__(self, config: SortConfig | None = None) -> None:
        self.config = config or SortConfig()
        self.reset()

    def reset(self) -> None:
        self.x = np.zeros((0, 7))
        self.P = np.zeros((0, 7, 7))
        self.ids = np.zeros(0, np.int64)
        self.hits = np.zeros(0, np.int64)
        self.streak = np.zeros(0, np.int64)  # consecutive matched frames
        self.misses = np.zeros(0, np.int64)
        self.frame = 0
        self._next_id = 1

    def _predict(self, motion: Motion) -> None:
        # a box's area must stay positive: stop shrinking at zero
        shrinking = self.x[:, 2] + self.x[:, 6] <= 0
        self.x[shrinking, 6] = 0.0
        self.x = self.x @ F.T  # x = F x
        self.P = F @ self.P @ F.T + Q  # P = F P F' + Q
        if self.config.compensate and len(motion) and len(self.x):
            self.x[:, :2] = transform_points(motion.previous_to_current, self.x[:, :2])

    def _update(self, rows: np.ndarray, z: FloatArray) -> None:
        P = self.P[rows]
        y = z - self.x[rows] @ H.T  # y = z - H x
        S = H @ P @ H.T + R  # S = H P H' + R
        K = P @ H.T @ np.linalg.inv(S)  # K = P H' S^-1
        self.x[rows] = self.x[rows] + np.einsum("nij,nj->ni", K, y)  # x = x + K y
        self.P[rows] = (np.eye(7) - K @ H) @ P  # P = (I - K H) P

    def associate(self, detections: Detections, motion: Motion) -> Tracks:
        c = self.config
        self.frame += 1
        self._predict(motion)
        predicted = to_xyxy(self.x) if len(self.x) else np.zeros((0, 4))
        iou = iou_matrix(predicted, detections.xyxy)
        rows = cols = np.zeros(0, np.int64)
        if iou.size:
            from scipy.optimize import linear_sum_assignment  # lazy: keeps plugin loading fast

            r, k = linear_sum_assignment(-iou)
            keep = iou[r, k] >= c.min_iou
            rows, cols = r[keep], k[keep]
        if rows.size:
            self._update(rows, to_z(detections.xyxy[cols]))
        matched = np.zeros(len(self.x), bool)
        matched[rows] = True
        self.hits = self.hits + matched
        self.streak = np.where(matched, self.streak + 1, 0)
        self.misses = np.where(matched, 0, self.misses + 1)

        fresh = np.setdiff1d(np.arange(len(detections)), cols)
        count = fresh.size
        x_new = np.zeros((count, 7))
        x_new[:, :4] = to_z(detections.xyxy[fresh])
        self.x = np.concatenate([self.x, x_new])
        self.P = np.concatenate([self.P, np.repeat(P0[None], count, axis=0)])
        self.ids = np.concatenate([self.ids, np.arange(self._next_id, self._next_id + count)])
        self._next_id += count
        self.hits = np.concatenate([self.hits, np.ones(count, np.int64)])
        self.streak = np.concatenate([self.streak, np.ones(count, np.int64)])
        self.misses = np.concatenate([self.misses, np.zeros(count, np.int64)])

        alive = self.misses <= c.max_age
        for name in ("x", "P", "ids", "hits", "streak", "misses"):
            setattr(self, name, getattr(self, name)[alive])
        # SORT reports a matched track once confirmed (or during the first frames)
        report = (self.misses == 0) & ((self.streak >= c.min_hits) | (self.frame <= c.min_hits))
        boxes = to_xyxy(self.x[report]) if report.any() else np.zeros((0, 4))
        return Tracks(boxes, self.ids[report])
