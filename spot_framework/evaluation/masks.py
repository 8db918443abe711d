"""Scoring foreground masks from any tool as CDnet's own evaluation does.

A results folder in CDnet's layout holds one binary image per frame and video,
``<category>/<video>/bin000001.png ...`` (foreground 255, background 0; png, jpg,
jpeg, bmp or ppm, the format of the first scored frame's); a folder
for one video may hold the images directly. Each frame of the video's temporal ROI
is counted against the labels inside its ``ROI.bmp``
(:func:`spot_framework.scoring.pixels.count_pixels`), and a video's figures come
from its summed counts, a category's are the mean of its videos', the overall the
mean of the categories'.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from spot_framework.datasets.opening import open_dataset
from spot_framework.errors import DataError, UsageError
from spot_framework.scoring.pixels import PixelCounts, count_pixels, overall_figures


def _masks_folder(pred: Path, category: str, video: str, alone: bool) -> Path:
    for folder in (pred / category / video, pred / video):
        if folder.is_dir():
            return folder
    if alone:
        return pred
    raise DataError(f"{pred}: no masks for {category}/{video} ({category}/{video}/bin*.png)")


EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".ppm")
"""The image formats CDnet's evaluation reads, in the order it tries them."""


def _extension(folder: Path, first: int) -> str:
    """The format of a video's masks: that of its first scored frame's (``first``, its
    number in the files' names), as CDnet's evaluation decides it."""
    for extension in EXTENSIONS:
        if (folder / f"bin{first:06d}{extension}").is_file():
            return extension
    raise DataError(
        f"{folder}: no bin{first:06d} mask (png, jpg, jpeg, bmp or ppm), the first "
        "frame of the temporal ROI"
    )


def video_counts(sequence: Any, folder: Path) -> PixelCounts:
    """One video's counts over its temporal ROI, from ``folder/bin%06d.EXT`` numbered
    as the video's frames are (from 1 in CDnet, from 0 in SBI2015; foreground where the
    image is exactly 255, as CDnet's comparator reads it)."""
    truth = sequence.pixel_truth
    counts = PixelCounts()
    extension = _extension(folder, truth.number(sequence.scored_frames.start))
    values = np.zeros(256, np.int64)  # what the masks hold, to say so if never 255
    for index in sequence.scored_frames:
        number = truth.number(index)
        path = folder / f"bin{number:06d}{extension}"
        image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if image is None:
            raise DataError(f"{path}: missing or unreadable mask (frame {number})")
        values += np.bincount(image.ravel(), minlength=256)
        try:
            counts += count_pixels(np.asarray(image) == 255, truth.labels(index), truth.roi)
        except ValueError as error:  # another size than the video's
            raise DataError(f"{path}: {error}") from None
    held = [int(v) for v in np.flatnonzero(values) if v != 0]
    if not values[255] and held:
        import warnings

        warnings.warn(
            f"{folder}: the masks hold no 255, CDnet's foreground, but "
            f"{', '.join(str(v) for v in held[:6])}: counted as background, as CDnet's "
            "comparator counts them (write foreground as 255)",
            MaskValueWarning,
            stacklevel=2,
        )
    return counts


class MaskValueWarning(UserWarning):
    """Predicted masks hold values but never 255, the only foreground CDnet counts."""


def evaluate_masks(spec: str, pred: Path) -> dict[str, Any]:
    """Every video of the dataset ``spec`` (pixel-labelled, e.g. ``cdnet:ROOT``)
    scored from the masks under ``pred``: per video, per category, overall."""
    sequences = list(open_dataset(spec).sequences())
    if not sequences or any(getattr(s, "pixel_truth", None) is None for s in sequences):
        raise UsageError(f"{spec}: mask evaluation needs pixel labels (a cdnet: dataset)")
    if not pred.is_dir():
        raise UsageError(f"{pred}: no such folder of masks")
    videos: dict[str, dict[str, Any]] = {}
    for sequence in sequences:
        category = str(getattr(sequence, "category", "unknown"))
        folder = _masks_folder(pred, category, sequence.name, len(sequences) == 1)
        counts = video_counts(sequence, folder)
        videos[sequence.name] = {
            "category": category,
            **counts.as_dict(),
            **counts.figures(),
        }
    categories, overall = overall_figures((v["category"], v) for v in videos.values())
    return {"videos": videos, "categories": categories, "overall": overall}
