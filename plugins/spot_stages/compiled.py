"""Compiled (numba) versions of Spot's loops over scattered pixels, each equal to its
NumPy reference to the bit (``tests/spot_stages/test_compiled.py``).

A background model marks a percent or two of a frame; the NumPy forms of DBSCAN's
noise test pass over every pixel of it (a box filter per disc width, a dilation).
These visit the marked pixels alone. :data:`AVAILABLE` says whether numba could be
imported; without it the stages run their NumPy references (the same results).
Compiled on first use and cached next to this module (numba's ``cache=True``).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from typing import Any

import numpy as np

AVAILABLE = importlib.util.find_spec("numba") is not None
"""Whether the compiled versions run (else the NumPy references do). numba itself is
imported on the first call (about half a second: every process that reads this module,
a pool worker, a command, need not pay it)."""


def _disc_counts(
    pixels: np.ndarray, rows: np.ndarray, cols: np.ndarray, offsets: np.ndarray
) -> np.ndarray:  # pragma: no cover - run compiled; tested against neighbour_counts
    """How many marked pixels of ``pixels`` (uint8 0/1) lie at each of ``offsets``
    ((K, 2) dy, dx) from each point ``(rows[i], cols[i])``, inside the frame."""
    height, width = pixels.shape
    counts = np.zeros(rows.size, np.int64)
    for i in range(rows.size):
        y, x = rows[i], cols[i]
        total = 0
        for k in range(offsets.shape[0]):
            yy, xx = y + offsets[k, 0], x + offsets[k, 1]
            if 0 <= yy < height and 0 <= xx < width:
                total += pixels[yy, xx]
        counts[i] = total
    return counts


def _near_any(
    pixels: np.ndarray, rows: np.ndarray, cols: np.ndarray, offsets: np.ndarray
) -> np.ndarray:  # pragma: no cover - run compiled; tested against survivors_from_counts
    """Whether a marked pixel of ``pixels`` lies at one of ``offsets`` from each point."""
    height, width = pixels.shape
    near = np.zeros(rows.size, np.bool_)
    for i in range(rows.size):
        y, x = rows[i], cols[i]
        for k in range(offsets.shape[0]):
            yy, xx = y + offsets[k, 0], x + offsets[k, 1]
            if 0 <= yy < height and 0 <= xx < width and pixels[yy, xx]:
                near[i] = True
                break
    return near


_JITTED: dict[str, Callable[..., Any]] = {}


def _jitted(function: Callable[..., Any]) -> Callable[..., Any]:
    """``function`` compiled by numba (``cache=True``: once per machine), on first use."""
    found = _JITTED.get(function.__name__)
    if found is None:
        import numba

        found = _JITTED[function.__name__] = numba.njit(cache=True, nogil=True)(function)
    return found


def disc_counts(
    pixels: np.ndarray, rows: np.ndarray, cols: np.ndarray, offsets: np.ndarray
) -> np.ndarray:
    """:func:`_disc_counts`, compiled."""
    return np.asarray(_jitted(_disc_counts)(pixels, rows, cols, offsets))


def near_any(
    pixels: np.ndarray, rows: np.ndarray, cols: np.ndarray, offsets: np.ndarray
) -> np.ndarray:
    """:func:`_near_any`, compiled."""
    return np.asarray(_jitted(_near_any)(pixels, rows, cols, offsets))
