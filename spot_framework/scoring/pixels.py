"""CDnet 2014's pixel-level measures, as its evaluation code defines them.

A method's final foreground mask (after the denoiser) is compared with the
ground-truth labels of each frame inside the video's temporal ROI, at the pixels
inside its spatial ROI (``ROI.bmp``, non-zero). The labels are CDnet's:

====== ================================================================
label  meaning, and how it is counted
====== ================================================================
0      static: background (a detection there is a false positive)
50     hard shadow: background, and a detection there is also a
       shadow error
85     outside the region of interest: not counted where ``ROI.bmp`` is
       black (CDnet's own comparator counts an 85 inside ``ROI.bmp`` as
       background; in CDnet's videos there is none)
170    unknown motion (object boundaries): never counted
255    motion: foreground
====== ================================================================

From a video's summed counts: ``Re = TP/(TP+FN)``, ``Sp = TN/(TN+FP)``,
``FPR = FP/(FP+TN)``, ``FNR = FN/(TP+FN)``, ``PWC = 100 (FN+FP)/(TP+FN+FP+TN)``,
``Pr = TP/(TP+FP)``, ``F = 2 Pr Re/(Pr+Re)``. A category's figure is the mean of
its videos' figures, the overall figure the mean of the categories'.

References
----------
Wang, Jodoin, Porikli, Konrad, Benezeth and Ishwar, "CDnet 2014: an expanded change
detection benchmark dataset", CVPR Workshops 2014.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

# the pixel-truth labels, re-exported where they were first defined
from spot_framework.types import MOTION as MOTION
from spot_framework.types import OUTSIDE as OUTSIDE
from spot_framework.types import SHADOW as SHADOW
from spot_framework.types import STATIC as STATIC
from spot_framework.types import UNKNOWN as UNKNOWN

FIGURES = ("re", "sp", "fpr", "fnr", "pwc", "precision", "f_measure")
"""The figures of a video, a category or the whole, in CDnet's results tables' order."""


@dataclass(frozen=True)
class PixelCounts:
    """Pixel counts of one or more frames: true and false positives and negatives,
    and the foreground pixels on hard shadow (``shadow_errors``, also false
    positives)."""

    tp: int = 0
    fp: int = 0
    fn: int = 0
    tn: int = 0
    shadow_errors: int = 0

    def __add__(self, other: PixelCounts) -> PixelCounts:
        return PixelCounts(
            self.tp + other.tp,
            self.fp + other.fp,
            self.fn + other.fn,
            self.tn + other.tn,
            self.shadow_errors + other.shadow_errors,
        )

    def figures(self) -> dict[str, float | None]:
        """Re, Sp, FPR, FNR, PWC, precision and F-measure (``None`` where undefined)."""
        tp, fp, fn, tn = self.tp, self.fp, self.fn, self.tn
        re = _ratio(tp, tp + fn)
        precision = _ratio(tp, tp + fp)
        f_measure = (
            None
            if re is None or precision is None or re + precision == 0
            else 2 * precision * re / (precision + re)
        )
        pwc = _ratio(100 * (fn + fp), tp + fn + fp + tn)
        return {
            "re": re,
            "sp": _ratio(tn, tn + fp),
            "fpr": _ratio(fp, fp + tn),
            "fnr": _ratio(fn, tp + fn),
            "pwc": pwc,
            "precision": precision,
            "f_measure": f_measure,
        }

    def as_dict(self) -> dict[str, int]:
        return {
            "tp": self.tp,
            "fp": self.fp,
            "fn": self.fn,
            "tn": self.tn,
            "shadow_errors": self.shadow_errors,
        }


def _ratio(numerator: float, denominator: float) -> float | None:
    return float(numerator) / denominator if denominator else None


def count_pixels(
    mask: np.ndarray, labels: np.ndarray, roi: np.ndarray | None = None
) -> PixelCounts:
    """One frame's counts: ``mask`` (foreground where true, or non-zero) against
    ``labels`` (CDnet's ground truth), inside ``roi`` (non-zero).

    With ``roi``, as CDnet's comparator (``Comparator.cpp`` of its evaluation code):
    every pixel inside ``roi`` whose label is not 170 counts, 255 as foreground and
    any other label as background. Without ``roi``, the 85 pixels (outside the region
    of interest) do not count either.
    """
    foreground = np.asarray(mask)
    foreground = foreground > 0 if foreground.dtype != bool else foreground
    labels = np.asarray(labels)
    if labels.ndim == 3:  # a ground-truth PNG read in colour: its channels are equal
        labels = labels[..., 0]
    if foreground.shape != labels.shape:
        raise ValueError(
            f"mask is {foreground.shape[1]}x{foreground.shape[0]}, the ground truth "
            f"{labels.shape[1]}x{labels.shape[0]}"
        )
    counted = labels != UNKNOWN
    if roi is not None:
        counted &= np.asarray(roi) > 0
    else:
        counted &= labels != OUTSIDE
    motion = labels == MOTION
    background = counted & ~motion
    motion &= counted
    return PixelCounts(
        tp=int(np.count_nonzero(motion & foreground)),
        fp=int(np.count_nonzero(background & foreground)),
        fn=int(np.count_nonzero(motion & ~foreground)),
        tn=int(np.count_nonzero(background & ~foreground)),
        shadow_errors=int(np.count_nonzero(counted & (labels == SHADOW) & foreground)),
    )


def mean_figures(figures: Iterable[Mapping[str, Any]]) -> dict[str, float | None]:
    """The mean of each figure over videos (a category) or categories (the whole), as
    CDnet averages them; ``None`` for a figure some member lacks."""
    members = list(figures)
    out: dict[str, float | None] = {}
    for name in FIGURES:
        values = [m.get(name) for m in members]
        known = [float(v) for v in values if v is not None]
        out[name] = float(np.mean(known)) if members and len(known) == len(values) else None
    return out


def overall_figures(
    videos: Iterable[tuple[str, Mapping[str, Any]]],
) -> tuple[dict[str, dict[str, float | None]], dict[str, float | None]]:
    """``(category, figures)`` per video -> each category's figures and the overall."""
    by_category: dict[str, list[Mapping[str, Any]]] = {}
    for category, figures in videos:
        by_category.setdefault(category, []).append(figures)
    categories = {name: mean_figures(members) for name, members in by_category.items()}
    return categories, mean_figures(categories.values())
