"""``spot.dbscan``: DBSCAN noise removal, then a closing (thesis Algorithm 4.9)."""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import cv2
import numpy as np
from pydantic import Field, model_validator

from spot_framework.stages import StageConfig, Step
from spot_framework.types import BoolArray
from spot_stages import compiled


def disc_kernel(eps: float) -> np.ndarray:
    """The pixel offsets within Euclidean distance ``eps`` of the centre, as a uint8 mask."""
    radius = int(math.floor(eps))
    offsets = np.arange(-radius, radius + 1)
    dy, dx = np.meshgrid(offsets, offsets, indexing="ij")
    return (dy * dy + dx * dx <= eps * eps).astype(np.uint8)


def neighbour_counts(mask: BoolArray, eps: float) -> np.ndarray:
    """How many foreground pixels (itself included) lie within ``eps`` of each pixel.

    The disc is a stack of horizontal runs: each row of it, ``dy`` from the centre, is
    ``2 w + 1`` pixels wide. So the count is the sum over ``dy`` of a horizontal box sum
    of width ``2 w + 1``, shifted by ``dy``: one box filter per distinct width and one
    addition per row, two to three times cheaper than the 2-D convolution for the
    radii Spot uses (which is kept for a disc of five pixels or fewer). The counts
    are exact integers at any radius (a float convolution gave 35.999996 for 36).
    """
    disc = disc_kernel(eps)  # eps < 1: the pixel alone (its neighbours are 1 px away)
    pixels = np.ascontiguousarray(mask, dtype=bool).view(np.uint8)
    if disc.sum() <= 5:
        small: np.ndarray = cv2.filter2D(pixels, cv2.CV_8U, disc, borderType=cv2.BORDER_CONSTANT)
        return small
    radius = disc.shape[0] // 2
    height = pixels.shape[0]
    half_widths = [(int(row.sum()) - 1) // 2 for row in disc]  # per dy = -radius .. radius
    # integer counts, in uint8 while the disc has at most 255 pixels (eps < 9)
    narrow = disc.sum() <= 255
    counts = np.zeros(pixels.shape, np.uint8 if narrow else np.uint16)
    depth = cv2.CV_8U if narrow else cv2.CV_16U
    for half in sorted(set(half_widths)):
        line = cv2.boxFilter(
            pixels, depth, (2 * half + 1, 1), normalize=False, borderType=cv2.BORDER_CONSTANT
        )
        for row, width in enumerate(half_widths):
            if width != half:
                continue
            dy = row - radius  # counts[y] += line[y + dy]; rows beyond the frame add nothing
            if abs(dy) >= height:  # a frame shorter than the disc: no row that far
                continue
            if dy >= 0:
                np.add(counts[: height - dy], line[dy:], out=counts[: height - dy])
            else:
                np.add(counts[-dy:], line[: height + dy], out=counts[-dy:])
    return counts


def survivors_from_counts(
    mask: BoolArray, counts: np.ndarray, eps: float, min_samples: int
) -> BoolArray:
    """Core pixels (``counts >= min_samples``) and the pixels within ``eps`` of one."""
    if min_samples <= 1:  # every point is a core point, whatever eps
        return mask.astype(bool)
    core = (counts >= min_samples) & mask
    if not core.any():  # no core pixel: everything is noise
        return np.zeros(mask.shape, dtype=bool)
    near_core = cv2.dilate(
        core.view(np.uint8), disc_kernel(eps), borderType=cv2.BORDER_CONSTANT, borderValue=0
    )
    survivors: BoolArray = mask & np.asarray(near_core).view(bool)  # 0 and 1
    return survivors


@dataclass(frozen=True)
class MarkedCounts:
    """The neighbour counts at the marked pixels alone: ``counts[i]`` is
    :func:`neighbour_counts`'s value at ``(rows[i], cols[i])``."""

    rows: np.ndarray
    cols: np.ndarray
    counts: np.ndarray


@functools.lru_cache(maxsize=64)
def disc_offsets(eps: float) -> np.ndarray:
    """The (dy, dx) offsets of :func:`disc_kernel`'s pixels from its centre, (K, 2) int64
    (read-only: kept per ``eps``)."""
    disc = disc_kernel(eps)
    offsets: np.ndarray = (np.argwhere(disc) - disc.shape[0] // 2).astype(np.int64)
    offsets.flags.writeable = False
    return offsets


def marked_neighbour_counts(mask: BoolArray, eps: float) -> MarkedCounts:
    """:func:`neighbour_counts` at the marked pixels only (compiled: a background's
    mask marks a percent or two of the frame; the same integers)."""
    pixels = np.ascontiguousarray(mask, dtype=bool).view(np.uint8)
    found = cv2.findNonZero(pixels)  # row by row, as np.nonzero, several times faster
    points = np.zeros((0, 2), np.int64) if found is None else found.reshape(-1, 2)
    rows = np.ascontiguousarray(points[:, 1], dtype=np.int64)
    cols = np.ascontiguousarray(points[:, 0], dtype=np.int64)
    counts = compiled.disc_counts(pixels, rows, cols, disc_offsets(eps))
    return MarkedCounts(rows, cols, counts)


MARKED_WORK = 1.0
"""The marked pixels' form runs where the share of the frame marked times the disc's
pixels is at most this: about where it stops being the cheaper (measured at 1024 px on
scattered masks, eps 3 and 6: ``benchmarks/results/speed.md``)."""


def marked_is_cheaper(mask: BoolArray, eps: float) -> bool:
    """Whether :func:`marked_neighbour_counts` beats the grid's passes on ``mask``."""
    pixels = np.ascontiguousarray(mask, dtype=bool).view(np.uint8)
    share = cv2.countNonZero(pixels) / max(1, pixels.size)
    return share * len(disc_offsets(eps)) <= MARKED_WORK


def survivors_from_marked(
    mask: BoolArray, marked: MarkedCounts, eps: float, min_samples: int
) -> BoolArray:
    """:func:`survivors_from_counts` from the marked pixels' counts (the same pixels)."""
    if min_samples <= 1:  # every point is a core point, whatever eps
        return mask.astype(bool)
    core = marked.counts >= min_samples
    survivors = np.zeros(mask.shape, dtype=bool)
    if not core.any():  # no core pixel: everything is noise
        return survivors
    cores = np.zeros(mask.shape, np.uint8)
    cores[marked.rows[core], marked.cols[core]] = 1
    # a marked pixel within eps of a core pixel (the disc is symmetric: the dilation's)
    near = compiled.near_any(cores, marked.rows, marked.cols, disc_offsets(eps))
    survivors[marked.rows[near], marked.cols[near]] = True
    return survivors


def dbscan_survivors_grid(mask: BoolArray, eps: float, min_samples: int) -> BoolArray:
    """The pixels DBSCAN does not call noise, computed exactly on the pixel grid.

    A foreground pixel is *core* when at least ``min_samples`` foreground pixels
    (itself included) lie within ``eps`` of it: one convolution with a disc. A pixel
    survives when it is core or within ``eps`` of a core pixel (a *border* point):
    one dilation of the core mask by the same disc. This is DBSCAN's noise test
    (Ester et al. 1996) with scikit-learn's semantics, without building clusters.
    """
    if min_samples <= 1:  # every point is a core point, whatever eps
        return mask.astype(bool)
    return survivors_from_counts(mask, neighbour_counts(mask, eps), eps, min_samples)


def dbscan_survivors_sklearn(mask: BoolArray, eps: float, min_samples: int) -> BoolArray:
    """The same with :class:`sklearn.cluster.DBSCAN` on (row, col) coordinates (reference)."""
    from sklearn.cluster import DBSCAN

    rows, cols = np.nonzero(mask)
    survivors = np.zeros(mask.shape, dtype=bool)
    if rows.size == 0:
        return survivors
    points = np.stack([rows, cols], axis=1).astype(np.float64)
    labels = DBSCAN(eps=eps, min_samples=min_samples).fit(points).labels_
    keep = labels != -1
    survivors[rows[keep], cols[keep]] = True
    return survivors


def fill_regions(pixels: np.ndarray, how: str = "holes") -> np.ndarray:
    """Every 8-connected region of a 0/1 uint8 mask filled to its outer outline (its
    holes closed; ``how="holes"``) or to its convex hull (``"hull"``), as 0/1. The
    regions' boxes are unchanged; a hull may join two regions whose hulls overlap."""
    contours, _ = cv2.findContours(pixels, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if how == "hull":
        contours = [cv2.convexHull(c) for c in contours]
    filled = np.zeros_like(pixels)
    cv2.drawContours(filled, contours, -1, 1, thickness=cv2.FILLED)
    return np.maximum(filled, pixels) if how == "hull" else filled


class DbscanConfig(StageConfig):
    eps: float = Field(2.5, gt=0, le=50, description="DBSCAN radius, px (thesis epsilon)")
    m: int = Field(9, ge=1, le=10_000, description="DBSCAN min_samples, the point itself included")
    ko: int = Field(5, ge=1, le=51, description="closing kernel side, px (thesis k_o)")
    fill: Literal["none", "holes", "hull"] = Field(
        "none",
        description="departure: each region the closing leaves, filled to its outline "
        "('holes') or to its convex hull ('hull'), so that the mask the pixel measures judge "
        "covers the objects, not only their moving edges (the boxes are the same)",
    )
    backend: Literal["grid", "sklearn"] = Field(
        "grid", description="'grid': exact convolution form; 'sklearn': the reference"
    )

    @model_validator(mode="after")
    def _warn_small_eps(self) -> DbscanConfig:
        if self.eps < 1 and self.m > 1:
            warnings.warn(
                f"spot.dbscan: eps={self.eps} < 1 px with m > 1: pixels are at least 1 "
                "apart, so no pixel has a neighbour and everything is noise (the mask will "
                "be empty; with m = 1 every pixel is kept)",
                stacklevel=2,
            )
        return self


class Dbscan:
    """DBSCAN noise removal, then dilate and erode by ``ko`` (thesis Algorithm 4.9).

    ``A'_t <- dbscan(A_t, eps, m); A'_t <- A'_t (+) k_o; A'_t <- A'_t (-) k_o``.

    References
    ----------
    Ester, M., Kriegel, H.-P., Sander, J., Xu, X. (1996). A density-based algorithm
    for discovering clusters in large spatial databases with noise. KDD.
    """

    name: ClassVar[str] = "spot.dbscan"
    kind: ClassVar[str] = "denoiser"
    Config: ClassVar[type[DbscanConfig]] = DbscanConfig
    compiled: ClassVar[bool] = compiled.AVAILABLE
    """The ``grid`` backend's counts and survivors at the marked pixels alone
    (:mod:`spot_stages.compiled`; the same pixels as the NumPy reference, which runs
    without numba)."""
    # the shared-work grid counts neighbours once per eps, finds the survivors once per
    # (eps, m), and closes (and fills) once per (eps, m, ko, fill)
    steps: ClassVar[tuple[Step, ...]] = (
        Step("neighbours", ("eps", "backend")),
        Step("survivors", ("m",)),
        Step("closing", ("ko", "fill")),
    )

    def __init__(self, config: DbscanConfig | None = None) -> None:
        self.config = config or DbscanConfig()
        self._kernel = np.ones((self.config.ko, self.config.ko), np.uint8)

    def reset(self) -> None:
        """Nothing to forget."""

    def denoise(self, mask: BoolArray) -> BoolArray:
        value: object = (mask,)
        for step in self.steps:
            value = self.step(step.name, value)
        return value  # type: ignore[return-value]

    def step(self, name: str, value: Any) -> Any:
        """One of :attr:`steps`: neighbours ``(mask,) -> (mask, counts)``, survivors
        ``-> survivors``, closing ``-> mask``."""
        c = self.config
        if name == "neighbours":
            (mask,) = value
            if c.backend == "sklearn":
                return mask, None
            if self.compiled and marked_is_cheaper(mask, c.eps):
                return mask, marked_neighbour_counts(mask, c.eps)  # spot_stages.compiled
            return mask, neighbour_counts(mask, c.eps)
        if name == "survivors":
            mask, counts = value
            if counts is None:  # the reference backend
                return dbscan_survivors_sklearn(mask, c.eps, c.m)
            if isinstance(counts, MarkedCounts):
                return survivors_from_marked(mask, counts, c.eps, c.m)
            return survivors_from_counts(mask, counts, c.eps, c.m)
        if name == "closing":
            if not value.any():  # a closing keeps an empty mask empty
                return value
            pixels = np.asarray(value, dtype=bool).view(np.uint8)
            if c.ko > 1:
                pixels = np.asarray(cv2.morphologyEx(pixels, cv2.MORPH_CLOSE, self._kernel))
            if c.fill != "none":
                pixels = fill_regions(pixels, c.fill)
            return pixels.view(bool)  # 0 and 1
        raise ValueError(f"spot.dbscan has no step {name!r}")
