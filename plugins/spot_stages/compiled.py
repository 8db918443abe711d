"""Compiled (numba) versions of Spot's loops over scattered pixels, each equal to its
NumPy reference to the bit (``tests/spot_stages/test_compiled.py``).

A background model marks a percent or two of a frame; the NumPy forms of DBSCAN's
noise test pass over every pixel of it (a box filter per disc width, a dilation).
These visit the marked pixels alone. :data:`AVAILABLE` says whether numba could be
imported; without it the stages run their NumPy references (the same results).
Compiled on first use and cached next to this module (numba's ``cache=True``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

numba: Any
try:
    import numba
except ImportError:  # pragma: no cover - numba is a dependency; a stripped install falls back
    numba = None

AVAILABLE = numba is not None
"""Whether the compiled versions run (else the NumPy references do)."""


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


def _compiled(function: Any) -> Any:
    return numba.njit(cache=True, nogil=True)(function) if numba is not None else None


disc_counts = _compiled(_disc_counts)
"""The compiled :func:`_disc_counts`, or None without numba."""
near_any = _compiled(_near_any)
"""The compiled :func:`_near_any`, or None without numba."""
