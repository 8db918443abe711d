"""CDnet 2014 (changedetection.net) in its own layout, whole or in part.

``ROOT/<category>/<video>/`` holds ``input/in000001.jpg ...``,
``groundtruth/gt000001.png ...`` (labels 0 static, 50 hard shadow, 85 outside the
region of interest, 170 unknown motion, 255 motion), ``ROI.bmp`` and
``temporalROI.txt`` (the first and last frame scored, 1-based). ``ROOT`` may be the
whole dataset, one category's folder, or one video's folder.

As CDnet's protocol has it, a method sees every frame from the first (its warm-up)
and only the frames of the temporal ROI are scored: at pixel level against the
labels (:mod:`spot_framework.scoring.pixels`), and at object level against boxes
derived from them (:func:`boxes_from_labels`). A CDnet video has no size limit of
its own for ``final`` and ``problem2`` (``max_target_size`` is ``None``).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from spot_framework.datasets.base import GroundTruth, declared_object_size, object_size_field
from spot_framework.datasets.loaders import ImageSequence
from spot_framework.errors import DataError, UsageError
from spot_framework.scoring.pixels import MOTION
from spot_framework.types import Frame

CATEGORIES = (
    "badWeather",
    "baseline",
    "cameraJitter",
    "dynamicBackground",
    "intermittentObjectMotion",
    "lowFramerate",
    "nightVideos",
    "PTZ",
    "shadow",
    "thermal",
    "turbulence",
)
"""CDnet 2014's eleven categories."""


class CdnetOptions(BaseModel):
    """Options of the ``cdnet`` dataset kind."""

    model_config = ConfigDict(extra="forbid")

    categories: str | None = Field(
        None, description="categories to read, ';'-separated (default: all found)"
    )
    videos: str | None = Field(None, description="videos to read, ';'-separated (default: all)")
    category: str | None = Field(
        None, description="the category of a lone video folder whose parent does not name it"
    )
    min_area: int = Field(
        25, ge=1, description="smallest ground-truth object kept as a box, in pixels"
    )
    frames: int | None = Field(
        None, ge=1, description="read only the first N frames (for a quick look)"
    )
    fps: float = Field(30.0, gt=0, description="frame rate (CDnet gives none)")
    object_size: float | None = object_size_field("none")


@dataclass
class PixelTruth:
    """A CDnet video's pixel-level ground truth: the labels of each frame, the spatial
    ROI (``ROI.bmp``, non-zero inside) and the temporal ROI (0-based, inclusive)."""

    folder: Path
    roi: np.ndarray | None
    first: int
    last: int

    def scored(self, index: int) -> bool:
        """Whether frame ``index`` (0-based) is inside the temporal ROI."""
        return self.first <= index <= self.last

    def labels(self, index: int) -> np.ndarray:
        """The labels of frame ``index`` (0-based): ``groundtruth/gt%06d.png``."""
        path = self.folder / f"gt{index + 1:06d}.png"
        labels = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if labels is None:
            raise DataError(f"{path}: missing or unreadable ground-truth image")
        return np.asarray(labels)


def boxes_from_labels(labels: np.ndarray, *, min_area: int = 25) -> tuple[np.ndarray, np.ndarray]:
    """The objects of one frame's labels: the 8-connected components of the motion
    label (255) of at least ``min_area`` pixels, as boxes ``(x0, y0, x1, y1)`` (the
    far edges exclusive) and their areas. Unknown motion (170, the objects' outlines)
    is not part of an object."""
    count, _, stats, _ = cv2.connectedComponentsWithStats(
        (labels == MOTION).astype(np.uint8), connectivity=8
    )
    stats = stats[1:count]
    keep = stats[:, cv2.CC_STAT_AREA] >= min_area
    x, y = stats[keep, cv2.CC_STAT_LEFT], stats[keep, cv2.CC_STAT_TOP]
    w, h = stats[keep, cv2.CC_STAT_WIDTH], stats[keep, cv2.CC_STAT_HEIGHT]
    boxes = np.stack([x, y, x + w, y + h], axis=1).astype(np.float64).reshape(-1, 4)
    return boxes, stats[keep, cv2.CC_STAT_AREA]


def link_tracks(frames: list[np.ndarray], first: int) -> GroundTruth:
    """Ground truth from per-frame boxes (``frames[i]`` is frame ``first + i``): a box
    takes the id of the previous frame's box it overlaps most (each id once per
    frame, the largest overlaps first), else a new id."""
    from spot_framework.geometry import iou_matrix

    all_frames, all_ids, all_boxes = [], [], []
    previous = np.zeros((0, 4))
    previous_ids = np.zeros(0, np.int64)
    next_id = 1
    for offset, boxes in enumerate(frames):
        ids = np.zeros(len(boxes), np.int64)
        if len(boxes) and len(previous):
            overlap = iou_matrix(boxes, previous)
            taken: set[int] = set()
            for flat in np.argsort(-overlap, axis=None):
                row, column = np.unravel_index(flat, overlap.shape)
                if overlap[row, column] <= 0:
                    break
                if ids[row] == 0 and int(column) not in taken:
                    ids[row] = previous_ids[column]
                    taken.add(int(column))
        for row in np.flatnonzero(ids == 0):
            ids[row] = next_id
            next_id += 1
        all_frames.append(np.full(len(boxes), first + offset, np.int64))
        all_ids.append(ids)
        all_boxes.append(boxes)
        previous, previous_ids = boxes, ids
    num_frames = first + len(frames)
    if not all_boxes:
        return GroundTruth.empty(num_frames)
    return GroundTruth(
        np.concatenate(all_frames), np.concatenate(all_ids), np.concatenate(all_boxes), num_frames
    )


@dataclass
class CdnetSequence:
    """One CDnet video: every frame, its pixel truth, and boxes derived from it."""

    name: str
    category: str
    folder: Path
    paths: list[Path]
    pixel_truth: PixelTruth
    min_area: int = 25
    fps: float = 30.0
    max_target_size: float | None = None
    object_size: float | None = None
    _truth: GroundTruth | None = field(default=None, repr=False)
    _size: tuple[int, int] | None = field(default=None, repr=False)

    @property
    def num_frames(self) -> int:
        return len(self.paths)

    @property
    def size(self) -> tuple[int, int]:
        if self._size is None:  # the first frame's, read once
            self._size = ImageSequence(self.name, self.paths).size
        return self._size

    @property
    def scored_frames(self) -> range:
        """The frames scored (0-based): the temporal ROI within the frames read."""
        return range(self.pixel_truth.first, min(self.pixel_truth.last, len(self.paths) - 1) + 1)

    @property
    def ground_truth(self) -> GroundTruth:
        """Boxes of the objects in the labels of the scored frames (read on first use)."""
        if self._truth is None:
            frames = []
            for index in self.scored_frames:
                labels = self.pixel_truth.labels(index)
                if self.pixel_truth.roi is not None:
                    labels = np.where(self.pixel_truth.roi > 0, labels, 0)
                frames.append(boxes_from_labels(labels, min_area=self.min_area)[0])
            truth = link_tracks(frames, self.scored_frames.start)
            self._truth = GroundTruth(truth.frames, truth.ids, truth.xyxy, self.num_frames)
        return self._truth

    def frames(self) -> Iterator[Frame]:
        return ImageSequence(self.name, self.paths, fps=self.fps).frames()

    def source_files(self) -> list[Path]:
        """Every file the frames and the labels come from (the data's fingerprint)."""
        labels = sorted(self.pixel_truth.folder.glob("gt*.png"))
        extra = [self.folder / name for name in ("ROI.bmp", "temporalROI.txt")]
        return [*self.paths, *labels, *(path for path in extra if path.is_file())]


def _numbered(folder: Path, prefix: str, suffix: str) -> list[Path]:
    paths = sorted(folder.glob(f"{prefix}[0-9]*{suffix}"))
    if not paths:
        raise DataError(f"{folder}: no {prefix}NNNNNN{suffix} files")
    return paths


def _read_video(folder: Path, category: str, options: CdnetOptions) -> CdnetSequence:
    inputs = _numbered(folder / "input", "in", ".jpg")
    for number, path in enumerate(inputs, start=1):
        if path.name != f"in{number:06d}.jpg":
            raise DataError(f"{path.parent}: frame {number} should be in{number:06d}.jpg")
    if options.frames is not None:
        inputs = inputs[: options.frames]
    roi_text = folder / "temporalROI.txt"
    try:
        first, last = (int(v) for v in roi_text.read_text(encoding="utf-8").split()[:2])
    except (OSError, ValueError):
        raise DataError(f"{roi_text}: expected two frame numbers, e.g. '470 1700'") from None
    if not 1 <= first <= last:
        raise DataError(f"{roi_text}: frames {first} to {last} is not a range")
    roi_image = folder / "ROI.bmp"
    roi = cv2.imread(str(roi_image), cv2.IMREAD_GRAYSCALE) if roi_image.is_file() else None
    if not (folder / "groundtruth").is_dir():
        raise DataError(f"{folder}: no groundtruth/ folder")
    truth = PixelTruth(folder / "groundtruth", roi, first - 1, last - 1)
    return CdnetSequence(
        folder.name,
        category,
        folder,
        inputs,
        truth,
        options.min_area,
        options.fps,
        object_size=declared_object_size(options.object_size, None),
    )


def _is_video(folder: Path) -> bool:
    return (folder / "input").is_dir() and (folder / "temporalROI.txt").is_file()


def _chosen(text: str | None) -> set[str] | None:
    return None if text is None else {v.strip() for v in text.split(";") if v.strip()}


@dataclass
class CdnetDataset:
    """The CDnet videos found under a root, filtered by category and video."""

    root: Path
    options: CdnetOptions

    @property
    def name(self) -> str:
        return f"cdnet:{self.root}"

    def videos(self) -> list[tuple[str, Path]]:
        """``(category, folder)`` of every video chosen, in CDnet's order."""
        root = self.root
        if _is_video(root):
            category = self.options.category or (
                root.parent.name if root.parent.name in CATEGORIES else "unknown"
            )
            found = [(category, root)]
        elif any(_is_video(child) for child in root.iterdir() if child.is_dir()):
            found = [(root.name, v) for v in sorted(root.iterdir()) if _is_video(v)]
        else:
            found = [
                (category.name, v)
                for category in sorted(root.iterdir())
                if category.is_dir()
                for v in sorted(category.iterdir())
                if _is_video(v)
            ]
        categories, videos = _chosen(self.options.categories), _chosen(self.options.videos)
        chosen = [
            (c, v)
            for c, v in found
            if (categories is None or c in categories) and (videos is None or v.name in videos)
        ]
        if not chosen:
            raise UsageError(
                f"{root}: no CDnet video (a folder with input/ and temporalROI.txt) "
                + ("matches the options" if found else "found")
            )
        return chosen

    def sequences(self) -> Iterator[CdnetSequence]:
        for category, folder in self.videos():
            yield _read_video(folder, category, self.options)


def open_cdnet(argument: str | None, options: dict[str, str]) -> CdnetDataset:
    from spot_framework.datasets.loaders import path_and_options

    root, parsed = path_and_options(
        "cdnet", argument, options, CdnetOptions, "cdnet:/data/CDnet2014:categories=baseline"
    )
    if not root.is_dir():
        raise UsageError(f"cdnet: {root} is not a folder")
    dataset = CdnetDataset(root, parsed)
    dataset.videos()  # nothing chosen is a usage error now, not when iterated
    return dataset
