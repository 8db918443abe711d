"""CDnet 2014 (changedetection.net) in its own layout, whole or in part.

``ROOT/<category>/<video>/`` holds ``input/in000001.jpg ...``,
``groundtruth/gt000001.png ...`` (labels 0 static, 50 hard shadow, 85 outside the
region of interest, 170 unknown motion, 255 motion), ``ROI.bmp`` and
``temporalROI.txt`` (the first and last frame scored, 1-based). ``ROOT`` may be the
whole dataset, one category's folder, or one video's folder. SBI2015's folders, as
distributed, are read the same way (numbered from 0, a ROI and temporal ROI only for
some): the pairing, the ROIs and the checks are :mod:`spot_framework.datasets.masks`'s.

As CDnet's protocol has it, a method sees every frame from the first (its warm-up)
and only the frames of the temporal ROI are scored: at pixel level against the
labels (:mod:`spot_framework.scoring.pixels`), and at object level against boxes
derived from them (:func:`boxes_from_labels`). A CDnet video has no size limit of
its own for ``final`` and ``problem2`` (``max_target_size`` is ``None``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from spot_framework.datasets.base import object_size_field
from spot_framework.datasets.masks import (
    CDNET_LABELS,
    LabelRule,
    Layout,
    MaskedSequence,
    PixelTruth,
    RoiSizeWarning,
    TemporalRoiWarning,
    VideoFolders,
    boxes_from_labels,
    find_videos,
    link_tracks,
    open_checked,
)

CdnetSequence = MaskedSequence
"""One CDnet (or SBI2015) video: a video of frames and masks in CDnet's layout."""

__all__ = [
    "CATEGORIES",
    "CDNET_LABELS",
    "CdnetDataset",
    "CdnetOptions",
    "CdnetSequence",
    "LabelRule",
    "Layout",
    "PixelTruth",
    "RoiSizeWarning",
    "TemporalRoiWarning",
    "boxes_from_labels",
    "link_tracks",
    "open_cdnet",
]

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


def _is_video(folder: Path) -> bool:
    return (folder / "input").is_dir() and (
        (folder / "temporalROI.txt").is_file() or (folder / "groundtruth").is_dir()
    )


@dataclass
class CdnetDataset(VideoFolders):
    """The CDnet videos found under a root, filtered by category and video."""

    options: CdnetOptions

    @property
    def name(self) -> str:
        return f"cdnet:{self.root}"

    def videos(self) -> list[tuple[str, Path]]:
        """``(category, folder)`` of every video chosen, in CDnet's order."""
        root = self.root
        lone = self.options.category or (
            root.parent.name if root.parent.name in CATEGORIES else "unknown"
        )
        return find_videos(
            root,
            _is_video,
            self.options.categories,
            self.options.videos,
            lone,
            "CDnet video (a folder with input/ and groundtruth/ or temporalROI.txt)",
        )


def open_cdnet(argument: str | None, options: dict[str, str]) -> CdnetDataset:
    example = "cdnet:/data/CDnet2014:categories=baseline"
    return open_checked("cdnet", argument, options, CdnetOptions, example, CdnetDataset)
