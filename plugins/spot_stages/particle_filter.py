"""``spot.particle_filter``: one particle filter per track (thesis Algorithms 6 to 6.5).

Each track ``i`` keeps ``P`` particles ``phi_ij``, each a box ``(x1, y1, x2, y2)``,
with weights ``w_ij``. Per frame, vectorised over every track and particle at once:

- predict (6.1): move each box by ``|N(0, sigma)| * diagonal`` in a uniform random
  direction, then jitter each corner coordinate by -1, 0 or +1;
- transform (6.2): map both corners by the previous-to-current homography, with the
  perspective divide;
- update (6.3): ``w_ij <- w_ij * max_r IoU(phi_ij, r)``. A particle that overlaps
  no region gets weight 0, unless no particle of its filter overlaps anything, in
  which case the track is unobserved this frame and keeps its weights;
- resample (6.4): the thesis relocates the particles onto the regions they observed,
  in proportion to the weight each region gathered; systematically resampled to
  exactly ``P`` particles, each new particle is the region its parent overlapped
  most. An unobserved filter keeps its particles;
- probability (6.5): ``gamma_ir = sum_j IoU(phi_ij, r) / P``.

Regions are then assigned to filters one-to-one, highest probability first; each
region left over starts a new track with a new id. A track unobserved for more than
``max_age`` frames ends (the thesis: ``max_age = 0``). The reported boxes are the
regions assigned this frame, with their track's id.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import Field

from spot_framework.generic.iou_tracker import greedy_match, greedy_match_pairs
from spot_framework.geometry import (
    iou_matrix,
    iou_pairs,
    is_identity,
    ordered_corners,
    transform_boxes,
)
from spot_framework.stages import StageConfig
from spot_framework.types import Detections, FloatArray, Motion, Tracks

DENSE_LIMIT = 40_000
"""Largest (tracks x particles x regions) IoU array the filter builds whole."""


class ParticleFilterConfig(StageConfig):
    particles: int = Field(5, ge=1, le=1000, description="particles per track (thesis P)")
    sigma: float = Field(
        0.01, ge=0, le=1, description="step size as a fraction of the box diagonal (thesis 0.01)"
    )
    max_age: int = Field(0, ge=0, le=1000, description="unobserved frames before a track ends")
    min_hits: int = Field(
        1, ge=1, le=1000, description="report a track only once it was observed this many frames"
    )
    seed: int = Field(0, ge=0, description="seed of the random generator")


class ParticleFilter:
    """Particle-filter associator of the thesis (Algorithms 6 to 6.5), vectorised.

    References
    ----------
    Crutchfield, C. L. (2023). UCSD thesis, Section 2.6.
    """

    name: ClassVar[str] = "spot.particle_filter"
    kind: ClassVar[str] = "associator"
    Config: ClassVar[type[ParticleFilterConfig]] = ParticleFilterConfig

    def __init__(self, config: ParticleFilterConfig | None = None) -> None:
        self.config = config or ParticleFilterConfig()
        self.reset()

    def reset(self) -> None:
        p = self.config.particles
        self.rng = np.random.default_rng(self.config.seed)
        self.phi = np.zeros((0, p, 4))  # particles, (T, P, 4)
        self.w = np.zeros((0, p))  # weights, (T, P)
        self.ids = np.zeros(0, dtype=np.int64)
        self.misses = np.zeros(0, dtype=np.int64)
        self.hits = np.zeros(0, dtype=np.int64)
        self._next_id = 1

    def _predict(self) -> None:
        """Algorithm 6.1: a random step proportional to the box size, and corner jitter."""
        t, p = self.w.shape
        if t == 0:
            return
        size = self.phi[..., 2:] - self.phi[..., :2]
        diagonal = np.hypot(size[..., 0], size[..., 1])
        step = np.abs(self.rng.normal(0.0, self.config.sigma, (t, p))) * diagonal
        angle = self.rng.uniform(0.0, 2 * np.pi, (t, p))
        dx, dy = np.cos(angle) * step, np.sin(angle) * step
        jitter = self.rng.integers(-1, 2, (t, p, 4))
        moved = self.phi.copy()
        moved[..., 0] += dx
        moved[..., 2] += dx
        moved[..., 1] += dy
        moved[..., 3] += dy
        moved += jitter
        self.phi = ordered_corners(moved)  # x1 <= x2, y1 <= y2 after the jitter

    def _transform(self, homography: FloatArray) -> None:
        """Algorithm 6.2: both corners through the homography, with the divide."""
        if self.phi.shape[0] == 0 or is_identity(homography):
            return
        self.phi = transform_boxes(homography, self.phi.reshape(-1, 4)).reshape(self.phi.shape)

    def _update_and_resample(
        self, best: FloatArray, region: np.ndarray, regions: FloatArray
    ) -> np.ndarray:
        """Algorithms 6.3 and 6.4; returns which tracks were observed, (T,).

        ``best``: each particle's best IoU with a region, (T, P); ``region``: that
        region (the first of equals; 0 for a particle that overlaps none).
        """
        t, p = self.w.shape
        observed: np.ndarray = np.asarray((best > 0).any(axis=1))
        if not observed.any():
            return observed
        # w_ij <- w_ij * IoU; a particle overlapping nothing gets 0 in an observed filter
        weights = np.where(observed[:, None], self.w * best, self.w)
        total = weights.sum(axis=1, keepdims=True)
        weights = np.where(total > 0, weights / np.where(total > 0, total, 1), 1.0 / p)
        # systematic resampling: one uniform offset per filter, P evenly spaced pointers
        pointers = (self.rng.uniform(0, 1, (t, 1)) + np.arange(p)[None, :]) / p
        cumulative = np.cumsum(weights, axis=1)
        cumulative[:, -1] = 1.0
        chosen = np.minimum(
            (cumulative[:, None, :] < pointers[:, :, None]).sum(axis=2), p - 1
        )  # (T, P) indices
        # relocate: each new particle is the region its parent observed (Algorithm 6.4)
        resampled = regions[np.take_along_axis(region, chosen, axis=1)]  # (T, P, 4)
        self.phi = np.where(observed[:, None, None], resampled, self.phi)
        self.w = np.where(observed[:, None], 1.0 / p, weights)
        return observed

    def _dense(self, regions: FloatArray) -> bool:
        """Whether the (T, P, R) IoU array is small enough to build whole; beyond, the
        overlapping pairs alone (the same values, see ``tests/spot_stages``)."""
        t, p = self.w.shape
        return t * p * len(regions) <= DENSE_LIMIT

    def _observe(self, regions: FloatArray) -> tuple[FloatArray, np.ndarray]:
        """Each particle's best IoU with a region and that region, (T, P) each."""
        t, p = self.w.shape
        if len(regions) == 0:
            return np.zeros((t, p)), np.zeros((t, p), np.int64)
        if self._dense(regions):
            iou = iou_matrix(self.phi.reshape(-1, 4), regions).reshape(t, p, len(regions))
            return iou.max(axis=2, initial=0.0), iou.argmax(axis=2)
        particle, found, iou = iou_pairs(self.phi.reshape(-1, 4), regions)
        best = np.zeros(t * p)
        region = np.zeros(t * p, np.int64)
        # per particle, the highest IoU and, among equals, the first region (argmax's)
        order = np.lexsort((found, -iou, particle))
        head = order[np.r_[True, particle[order][1:] != particle[order][:-1]]]
        best[particle[head]] = iou[head]
        region[particle[head]] = found[head]
        return best.reshape(t, p), region.reshape(t, p)

    def _assign(self, regions: FloatArray) -> tuple[np.ndarray, np.ndarray]:
        """Algorithm 6.5, ``gamma_ir = sum_j IoU(phi_ij, r) / P``, then regions to
        filters one-to-one, highest probability first."""
        t, p = self.w.shape
        if self._dense(regions):
            iou = iou_matrix(self.phi.reshape(-1, 4), regions).reshape(t, p, len(regions))
            return greedy_match(iou.sum(axis=1) / p, 1e-12)  # (T, R)
        particle, found, iou = iou_pairs(self.phi.reshape(-1, 4), regions)
        # summed over the particles in order (the pairs are row-major), as the dense sum
        pair = (particle // p) * len(regions) + found
        keys, inverse = np.unique(pair, return_inverse=True)
        gamma = np.bincount(inverse, weights=iou, minlength=len(keys)) / p
        return greedy_match_pairs(keys // len(regions), keys % len(regions), gamma, 1e-12)

    def associate(self, detections: Detections, motion: Motion) -> Tracks:
        c = self.config
        regions = detections.xyxy
        t, p = self.w.shape
        if t:
            self._predict()
            self._transform(motion.previous_to_current)
            best, region = self._observe(regions)
            self._update_and_resample(best, region, regions)
            rows, cols = self._assign(regions)
        else:
            rows = cols = np.zeros(0, np.int64)

        assigned = np.zeros(t, bool)
        assigned[rows] = True
        self.misses = np.where(assigned, 0, self.misses + 1)
        self.hits = self.hits + assigned
        box_of_track = np.full((t, 4), np.nan)
        box_of_track[rows] = regions[cols]

        unassigned = np.ones(len(regions), bool)
        unassigned[cols] = False
        fresh = np.flatnonzero(unassigned)
        new_ids = np.arange(self._next_id, self._next_id + fresh.size, dtype=np.int64)
        self._next_id += fresh.size

        alive = self.misses <= c.max_age
        self.phi = np.concatenate([self.phi[alive], np.repeat(regions[fresh][:, None], p, 1)])
        self.w = np.concatenate([self.w[alive], np.full((fresh.size, p), 1.0 / p)])
        self.ids = np.concatenate([self.ids[alive], new_ids])
        self.misses = np.concatenate([self.misses[alive], np.zeros(fresh.size, np.int64)])
        self.hits = np.concatenate([self.hits[alive], np.ones(fresh.size, np.int64)])
        boxes = np.concatenate([box_of_track[alive], regions[fresh]])

        report = (self.misses == 0) & (self.hits >= c.min_hits)
        return Tracks(boxes[report], self.ids[report])
