"""Pareto fronts, ADRS and hypervolume for objectives to minimise or maximise.

Objectives are columns of an (N, M) array with a direction each, ``"min"`` or
``"max"``. Internally everything is turned into minimisation (maximised objectives
are negated for dominance, and handled by their own relative-distance form in ADRS).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from spot_framework.types import FloatArray

Directions = Sequence[str]


def _as_min(values: FloatArray, directions: Directions) -> FloatArray:
    signs = np.array([1.0 if d == "min" else -1.0 for d in directions])
    result: FloatArray = np.asarray(values, np.float64) * signs
    return result


def pareto_mask(values: FloatArray, directions: Directions) -> np.ndarray:
    """Which rows are non-dominated (ties: identical rows are all kept)."""
    if len(values) == 0:
        return np.zeros(0, bool)
    points = _as_min(np.asarray(values, np.float64).reshape(len(values), -1), directions)
    if points.shape[1] == 2:
        return _pareto_mask_2d(points)
    if points.shape[1] == 3:
        return _pareto_mask_3d(points)
    return pareto_mask_pairwise(points)


def pareto_mask_pairwise(points: FloatArray) -> np.ndarray:
    """Any number of minimised objectives: each point against all the others (the
    reference the faster two- and three-objective filters are measured against)."""
    count = len(points)
    keep = np.ones(count, bool)
    for i in range(count):
        if not keep[i]:
            continue
        dominated = np.all(points <= points[i], axis=1) & np.any(points < points[i], axis=1)
        if dominated.any():
            keep[i] = False
            continue
        # i dominates these: drop them now to save work
        worse = np.all(points[i] <= points, axis=1) & np.any(points[i] < points, axis=1)
        keep &= ~worse
    return keep


def _pareto_mask_2d(points: FloatArray) -> np.ndarray:
    """Two minimised objectives in O(n log n): sort, then running minima."""
    count = len(points)
    keep = np.ones(count, bool)
    if count == 0:
        return keep
    x, y = points[:, 0], points[:, 1]
    order = np.lexsort((y, x))  # by x, then y
    xs, ys = x[order], y[order]
    # the smallest y among the points sorted before each one (x <=, and y <= on ties)
    before = np.concatenate(([np.inf], np.minimum.accumulate(ys)[:-1]))
    # the smallest y among points with a strictly smaller x
    group_start = np.flatnonzero(np.concatenate(([True], xs[1:] != xs[:-1])))
    starts = np.repeat(group_start, np.diff(np.append(group_start, count)))
    strictly = before[starts]
    dominated = (before < ys) | (strictly <= ys)
    keep[order] = ~dominated
    return keep


def _pareto_mask_3d(points: FloatArray) -> np.ndarray:
    """Three minimised objectives: a sweep along the first, keeping the (second,
    third) staircase of the points already passed (O(n log n) queries; the generic
    pairwise filter took seconds on a 14,400-candidate space).

    A point is dominated by an earlier group (a smaller first objective) when some
    staircase point is at or below it in both others; within a group of equal first
    objectives, by the two-objective filter of the group.
    """
    from bisect import bisect_left, bisect_right

    count = len(points)
    keep = np.ones(count, bool)
    order = np.lexsort((points[:, 2], points[:, 1], points[:, 0]))
    xs = points[order, 0]
    starts = np.flatnonzero(np.concatenate(([True], xs[1:] != xs[:-1])))
    ends = np.append(starts[1:], count)
    ys: list[float] = []  # the staircase: y ascending, z strictly descending
    zs: list[float] = []
    for start, end in zip(starts, ends, strict=True):
        group = order[start:end]
        for index in group:
            y, z = points[index, 1], points[index, 2]
            at = bisect_right(ys, y) - 1
            if at >= 0 and zs[at] <= z:
                keep[index] = False
        if len(group) > 1:
            keep[group] &= _pareto_mask_2d(points[group, 1:])
        for index in group:
            y, z = points[index, 1], points[index, 2]
            at = bisect_right(ys, y) - 1
            if at >= 0 and zs[at] <= z:
                continue  # nothing new below it
            first = bisect_left(ys, y)
            last = first
            while last < len(ys) and zs[last] >= z:
                last += 1
            ys[first:last] = [y]
            zs[first:last] = [z]
    return keep


def _staircase(front: FloatArray, bound: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The front's non-dominated points under ``bound``, by the first objective."""
    front = np.asarray(front, np.float64).reshape(-1, 2)
    bound = np.asarray(bound, np.float64).reshape(2)
    front = front[np.all(front < bound, axis=1)]
    if len(front):
        front = front[pareto_mask(front, ["min", "min"])]
        front = front[np.lexsort((front[:, 1], front[:, 0]))]
    return front, bound


def hypervolume_gains_2d(
    front: FloatArray, candidates: FloatArray, bound: FloatArray
) -> FloatArray:
    """The hypervolume each candidate alone would add to ``front`` (both minimised).

    Vectorised over candidates: the region a front dominates under ``bound`` is a
    staircase; a candidate adds the part of its own box above the staircase.
    """
    candidates = np.asarray(candidates, np.float64).reshape(-1, 2)
    front, bound = _staircase(front, bound)
    # staircase: height bound_y left of the first x, then the running minimum of y
    edges = np.concatenate(([-np.inf], front[:, 0], [bound[0]]))
    heights = np.concatenate(([bound[1]], np.minimum.accumulate(front[:, 1])))
    cx = np.minimum(candidates[:, :1], bound[0])
    cy = np.minimum(candidates[:, 1:], bound[1])
    width = np.clip(
        np.minimum(edges[None, 1:], bound[0]) - np.maximum(edges[None, :-1], cx), 0, None
    )
    height = np.clip(heights[None, :] - cy, 0, None)
    gains: FloatArray = (width * height).sum(axis=1)
    return gains


def hypervolume_gains(front: FloatArray, candidates: FloatArray, bound: FloatArray) -> FloatArray:
    """The hypervolume each candidate alone would add to ``front`` (all minimised), for
    two or three objectives.

    Three: the volume a candidate adds is the integral, over the last objective from
    the candidate's value up to the bound, of the area it adds in the first two to the
    front points at or below that height. That area is constant between consecutive
    heights of the front points, so the volume is a sum of :func:`hypervolume_gains_2d`
    over those slabs, each vectorised over the candidates.
    """
    count = len(np.atleast_1d(bound))
    if count == 2:
        return hypervolume_gains_2d(front, candidates, bound)
    if count != 3:
        raise ValueError(f"hypervolume gains take two or three objectives, got {count}")
    candidates = np.asarray(candidates, np.float64).reshape(-1, 3)
    front = np.asarray(front, np.float64).reshape(-1, 3)
    bound = np.asarray(bound, np.float64).reshape(3)
    front = front[np.all(front < bound, axis=1)]
    front = front[np.argsort(front[:, 2], kind="stable")]
    heights = np.concatenate((np.unique(front[:, 2]), [bound[2]]))
    gains = np.zeros(len(candidates))
    lower = np.minimum(candidates[:, 2], bound[2])
    below = -np.inf
    for top in heights:
        # slab (below, top]: the front points at or below `below` are the active ones
        active = front[front[:, 2] <= below, :2]
        thickness = np.clip(top - np.maximum(lower, below), 0, None)
        if np.any(thickness > 0):
            gains += thickness * hypervolume_gains_2d(active, candidates[:, :2], bound[:2])
        below = top
    return gains


def expected_hypervolume_gains_2d(
    front: FloatArray, mean: FloatArray, std: FloatArray, bound: FloatArray
) -> FloatArray:
    """The expected hypervolume each candidate would add to ``front`` (both minimised),
    its two objectives independent normals (``mean``, ``std``): the exact 2-D
    expected hypervolume improvement (Emmerich et al. 2016), in closed form.

    The region above the front's staircase is a row of strips ``[e_i, e_i+1] x
    [h_i, bound_y]``; a candidate at (X, Y) adds ``(min(e_i+1, bound_x) - max(e_i, X))^+
    (h_i - Y)^+`` from each. X and Y are independent, so the expectation is the sum
    over strips of ``(psi_x(e_i+1) - psi_x(e_i)) psi_y(h_i)``, where ``psi(t) =
    E[(t - Z)^+] = (t - mu) Phi(z) + sigma phi(z)``, z = (t - mu) / sigma. With
    ``std`` 0 it is :func:`hypervolume_gains_2d`.
    """
    from scipy.stats import norm

    mean = np.asarray(mean, np.float64).reshape(-1, 2)
    std = np.asarray(std, np.float64).reshape(-1, 2)
    front, bound = _staircase(front, bound)
    edges = np.concatenate((front[:, 0], [bound[0]]))  # the first strip starts at -inf
    heights = np.concatenate(([bound[1]], np.minimum.accumulate(front[:, 1])))

    def psi(t: FloatArray, mu: FloatArray, sigma: FloatArray) -> FloatArray:
        gap = t[None, :] - mu[:, None]
        s = sigma[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(s > 0, gap / np.where(s > 0, s, 1.0), 0.0)
            value = np.where(s > 0, gap * norm.cdf(z) + s * norm.pdf(z), np.clip(gap, 0, None))
        result: FloatArray = value
        return result

    upper = psi(edges, mean[:, 0], std[:, 0])
    lower = np.concatenate((np.zeros((len(mean), 1)), upper[:, :-1]), axis=1)
    gains: FloatArray = ((upper - lower) * psi(heights, mean[:, 1], std[:, 1])).sum(axis=1)
    return gains


def adrs(reference: FloatArray, approximation: FloatArray, directions: Directions) -> float:
    """Average Distance to Reference Set (Palermo, Silvano, Zaccaria 2009).

    ``ADRS = 1/|R| sum_{r in R} min_{a in A} d(r, a)`` with
    ``d(r, a) = max_j max(0, (a_j - r_j) / |r_j|)`` for an objective to minimise and
    ``max(0, (r_j - a_j) / |r_j|)`` for one to maximise: how much worse, relatively,
    the best approximating point is than each reference point, on its worst
    objective. 0 when the approximation contains the reference front. ``R`` is a set:
    configurations that score the same (an exhaustive front can hold several) count
    once.
    """
    distances = reference_distances(reference, approximation, directions)
    return float(distances.mean()) if distances.size else 0.0


def reference_distances(
    reference: FloatArray, approximation: FloatArray, directions: Directions
) -> FloatArray:
    """Each distinct reference point's ``min_a d(r, a)`` (see :func:`adrs`), in the
    order of ``np.unique``: which points of a front a run misses, and by how much."""
    reference = np.unique(np.asarray(reference, np.float64).reshape(-1, len(directions)), axis=0)
    approximation = np.asarray(approximation, np.float64).reshape(-1, len(directions))
    if len(approximation) == 0:
        return np.full(len(reference), np.inf)
    signs = np.array([1.0 if d == "min" else -1.0 for d in directions])
    scale = np.maximum(np.abs(reference), 1e-12)
    # (R, A, M): relative excess of each approximating point over each reference point
    excess = (approximation[None, :, :] - reference[:, None, :]) * signs / scale[:, None, :]
    distances: FloatArray = np.maximum(excess, 0.0).max(axis=2).min(axis=1)
    return distances


def hypervolume_2d(
    values: FloatArray, directions: Directions, reference_point: FloatArray
) -> float:
    """Area dominated by the points and bounded by ``reference_point`` (two objectives)."""
    if len(directions) != 2:
        raise ValueError("hypervolume_2d takes exactly two objectives")
    points = _as_min(np.asarray(values, np.float64).reshape(-1, 2), directions)
    bound = _as_min(np.asarray(reference_point, np.float64).reshape(1, 2), directions)[0]
    points = points[np.all(points < bound, axis=1)]
    if len(points) == 0:
        return 0.0
    front = points[pareto_mask(points, ["min", "min"])]
    front = front[np.argsort(front[:, 0])]
    area, previous_y = 0.0, bound[1]
    for x, y in front:
        if y < previous_y:
            area += (bound[0] - x) * (previous_y - y)
            previous_y = y
    return float(area)
