"""``cvat:PATH``: CVAT "for video 1.1" XML tracks plus the video (the baboon layout).

``PATH`` is the XML file, or a folder holding one ``.xml`` file and either a video
file or a folder of frames. Boxes with ``outside="1"`` are absent; ``occluded="1"``
boxes are kept (``drop_occluded=true`` drops them). Frames are renumbered from the
first kept frame. ``thesis=true`` applies the thesis's selection: frames 90 to 419 and
only the boxes that move, a box moving when its IoU with the same track somewhere
within 20 frames before or 30 after is at most 0.425.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from pathlib import Path

import numpy as np
from pydantic import Field

from spot_framework.datasets.base import (
    BABOON_OBJECT_SIZE,
    GroundTruth,
    announce_default_size,
    declared_object_size,
    object_size_source,
)
from spot_framework.datasets.loaders import (
    IMAGE_SUFFIXES,
    FolderDataset,
    ImageSequence,
    LoaderOptions,
    VideoSequence,
    images_in,
    path_and_options,
)
from spot_framework.errors import DataError, UsageError
from spot_framework.geometry import iou_matrix

VIDEO_SUFFIXES = {".mp4", ".avi", ".mov", ".mkv", ".m4v", ".mpg", ".mpeg"}
THESIS_RANGE = (90, 419)


class CvatOptions(LoaderOptions):
    thesis: bool = Field(False, description="frames 90-419 and moving boxes only, as the thesis")
    first: int | None = Field(None, ge=1, description="first frame kept (1-based)")
    last: int | None = Field(None, ge=1, description="last frame kept (1-based, inclusive)")
    moving_only: bool = Field(False, description="keep only the boxes that move")
    drop_occluded: bool = Field(False, description="drop boxes marked occluded")


def read_cvat_tracks(path: Path, *, drop_occluded: bool = False) -> GroundTruth:
    """All present boxes of a CVAT video XML, 0-based frames as CVAT numbers them."""
    try:
        tree = ElementTree.parse(path)
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except ElementTree.ParseError as error:
        line = error.position[0] if hasattr(error, "position") else "?"
        raise DataError(f"{path}:{line}: not well-formed XML: {error}") from None
    root = tree.getroot()
    if root.tag != "annotations":
        raise DataError(
            f"{path}: not a CVAT annotation file (root element <{root.tag}>, expected "
            "<annotations> as CVAT's 'for video 1.1' export writes)"
        )
    tracks = root.findall("track")
    if not tracks and root.find("image") is not None:
        raise DataError(
            f"{path}: CVAT 'for images' export (per-image boxes, no tracks); export the "
            "task as 'CVAT for video 1.1'"
        )
    size = root.find("meta/task/size")
    count = None
    if size is not None and size.text:
        count = _whole(size.text, f"{path}: <meta><task><size>")
        if count < 1:
            raise DataError(f"{path}: <meta><task><size> is {count}: the task has no frame")
    frames, ids, boxes = [], [], []
    seen_ids: set[int] = set()
    for track in tracks:
        ident = _whole(track.get("id", ""), f"{path}: a <track>'s id")
        if ident in seen_ids:
            raise DataError(f"{path}: track id {ident} is used by two <track> elements")
        seen_ids.add(ident)
        for box in track.findall("box"):
            if box.get("outside") == "1":
                continue
            if drop_occluded and box.get("occluded") == "1":
                continue
            where = f"{path}: track {ident}"
            frame = _whole(box.get("frame", ""), f"{where}: a <box>'s frame")
            where = f"{where}, frame {frame}"
            try:
                coords = [float(box.get(k, "")) for k in ("xtl", "ytl", "xbr", "ybr")]
            except ValueError:
                raise DataError(f"{where}: a <box> lacks a numeric xtl/ytl/xbr/ybr") from None
            if frame < 0:
                raise DataError(f"{where}: frames are numbered from 0")
            if count is not None and frame >= count:
                raise DataError(f"{where}: past the task's last frame ({count - 1})")
            if not all(np.isfinite(coords)):
                raise DataError(f"{where}: box {coords} is not finite")
            if coords[2] < coords[0] or coords[3] < coords[1]:
                raise DataError(f"{where}: box {coords} has xbr < xtl or ybr < ytl")
            frames.append(frame)
            ids.append(ident)
            boxes.append(coords)
    last = max(frames, default=-1) + 1
    return GroundTruth(
        np.array(frames, np.int64),
        np.array(ids, np.int64),
        np.array(boxes, np.float64).reshape(-1, 4),
        max(count or 0, last),
    )


def _whole(text: str, what: str) -> int:
    """A whole number from the XML, or an error saying which attribute it was."""
    try:
        return int(text.strip())
    except ValueError:
        raise DataError(f"{what} is {text!r}, not a whole number") from None


def moving_boxes(
    truth: GroundTruth, *, before: int = 20, after: int = 30, threshold: float = 0.425
) -> np.ndarray:
    """Which boxes move: IoU with the same track within the window is at most ``threshold``."""
    moving = np.zeros(len(truth), bool)
    for ident in truth.track_ids:
        rows = np.nonzero(truth.ids == ident)[0]
        frames = truth.frames[rows]
        iou = iou_matrix(truth.xyxy[rows], truth.xyxy[rows])
        near = (frames[None, :] >= frames[:, None] - before) & (
            frames[None, :] <= frames[:, None] + after
        )
        moving[rows] = np.any(near & (iou <= threshold), axis=1)
    return moving


def open_cvat(argument: str | None, options: dict[str, str]) -> FolderDataset:
    """Factory of the ``cvat`` dataset kind."""
    path, parsed = path_and_options(
        "cvat", argument, options, CvatOptions, "cvat:/data/baboons (XML plus video or frames)"
    )
    if not path.exists():
        raise DataError(f"{path}: no such file or folder")
    folder = path.parent if path.is_file() else path
    xml = path if path.is_file() else None
    if xml is None:
        candidates = sorted(folder.glob("*.xml"))
        if len(candidates) != 1:
            raise DataError(f"{folder}: expected one CVAT .xml file, found {len(candidates)}")
        xml = candidates[0]
    truth = read_cvat_tracks(xml, drop_occluded=parsed.drop_occluded)
    first, last = THESIS_RANGE if parsed.thesis else (None, None)
    first = parsed.first or first or 1
    last = parsed.last or last or truth.num_frames
    if last < first:
        raise UsageError(f"cvat: last frame {last} is before first frame {first}")
    keep = (truth.frames >= first - 1) & (truth.frames <= last - 1)
    if parsed.moving_only or parsed.thesis:
        keep &= moving_boxes(truth)
    count = last - first + 1
    renumbered = GroundTruth(
        truth.frames[keep] - (first - 1), truth.ids[keep], truth.xyxy[keep], count
    )
    videos = sorted(p for p in folder.iterdir() if p.suffix.lower() in VIDEO_SUFFIXES)
    max_size = parsed.max_size or 55.0
    object_size = declared_object_size(parsed.object_size, BABOON_OBJECT_SIZE)
    source = object_size_source(
        parsed.object_size, BABOON_OBJECT_SIZE, "cvat's default (the baboon footage's animals)"
    )
    if parsed.object_size is None:
        announce_default_size("cvat", BABOON_OBJECT_SIZE, "the baboon footage's animals")
    sequence: ImageSequence | VideoSequence
    if videos:
        sequence = VideoSequence(
            xml.stem,
            videos[0],
            ground_truth=renumbered,
            max_target_size=max_size,
            object_size=object_size,
            object_size_source=source,
            on_error=parsed.on_error,
            first=first - 1,
            count=count,
        )
    else:
        frames_dir = next(
            (
                p
                for p in sorted(folder.iterdir())
                if p.is_dir() and any(q.suffix.lower() in IMAGE_SUFFIXES for q in p.iterdir())
            ),
            None,
        )
        if frames_dir is None:
            raise DataError(f"{folder}: no video file and no folder of frames beside {xml.name}")
        paths = images_in(frames_dir)[first - 1 : last]
        sequence = ImageSequence(
            xml.stem,
            paths,
            ground_truth=renumbered,
            max_target_size=max_size,
            object_size=object_size,
            object_size_source=source,
            on_error=parsed.on_error,
        )
    if renumbered.num_frames and len(renumbered) and renumbered.frames.max() >= sequence.num_frames:
        late = int(renumbered.frames.max()) + first
        raise DataError(
            f"{xml}: a box on frame {late - 1} (0-based), past the last of the "
            f"{sequence.num_frames + first - 1} frames of {getattr(sequence, 'path', folder)}"
        )
    sequence.truth_files.append(xml)
    return FolderDataset(f"cvat:{path}", [sequence])
