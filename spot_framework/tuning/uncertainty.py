"""How sure a study's means are: bootstrap intervals over sequences, and paired
comparisons between methods.

A study's held-out F1 of a method on a dataset is a mean over its sequences, and the
sequences are a sample of the videos a user will bring. The interval says how far that
mean could move with another sample of as many sequences:
:func:`bootstrap_interval` resamples the sequences with replacement (``resamples``
times, a fixed seed, so a report is reproducible) and takes the percentile interval of
the resampled means (Efron and Tibshirani 1993, ch. 13). Two methods scored on the same
sequences are compared *paired* (:func:`paired_share`): each resample draws one set of
sequences for both, and the share of resamples in which the first method's mean beats
the second's (ties counted half) says how often the data carry the ranking; a share
of at least ``SUPPORTED`` (0.95) is a ranking the data support.

Reference: Efron, B., Tibshirani, R. J. (1993). *An Introduction to the Bootstrap*.
Chapman & Hall.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

RESAMPLES = 10_000
"""Resamples of the sequences per interval or comparison."""

LEVEL = 0.95
"""The intervals' coverage."""

SUPPORTED = 0.95
"""The share of resamples in which one method must beat another for the ranking to be
stated as supported."""


def _draws(count: int, resamples: int, seed: int) -> np.ndarray:
    """``resamples`` draws of ``count`` sequence indices with replacement."""
    return np.random.default_rng(seed).integers(0, count, size=(resamples, count))


def bootstrap_means(
    values: Sequence[float], *, resamples: int = RESAMPLES, seed: int = 0
) -> np.ndarray:
    """The means of ``resamples`` resamples of ``values`` (with replacement)."""
    data = np.asarray(values, dtype=float)
    means: np.ndarray = data[_draws(len(data), resamples, seed)].mean(axis=1)
    return means


def bootstrap_interval(
    values: Sequence[float],
    *,
    level: float = LEVEL,
    resamples: int = RESAMPLES,
    seed: int = 0,
) -> tuple[float, float] | None:
    """The percentile bootstrap interval of the mean of ``values`` at ``level``; None for
    fewer than two values (one sequence says nothing of the spread)."""
    if len(values) < 2:
        return None
    means = bootstrap_means(values, resamples=resamples, seed=seed)
    tail = (1 - level) / 2 * 100
    low, high = np.percentile(means, [tail, 100 - tail])
    return float(low), float(high)


def paired_share(
    first: Sequence[float],
    second: Sequence[float],
    *,
    resamples: int = RESAMPLES,
    seed: int = 0,
) -> float:
    """The share of paired resamples of the sequences in which ``first``'s mean is
    above ``second``'s (ties count half); ``first[i]`` and ``second[i]`` are the two
    methods' scores on the same sequence."""
    a, b = np.asarray(first, dtype=float), np.asarray(second, dtype=float)
    if a.shape != b.shape or len(a) == 0:
        raise ValueError("a paired comparison needs both methods' scores on the same sequences")
    draws = _draws(len(a), resamples, seed)
    difference = (a - b)[draws].mean(axis=1)
    return float(np.mean(difference > 0) + 0.5 * np.mean(difference == 0))
