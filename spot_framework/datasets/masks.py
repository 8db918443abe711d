"""Videos of frames and masks: the pixel ground truth every such layout shares.

A video folder holds its frames and a mask per frame in two folders, paired by the
number that ends each file's name; optionally a spatial ROI (``ROI.bmp``, non-zero
inside) and a temporal ROI (``temporalROI.txt``, the first and last frame scored, in
the files' own numbering). CDnet 2014 and SBI2015 are such layouts
(:mod:`spot_framework.datasets.cdnet`); the ``masks`` kind reads any other, with
options for its folders' and files' names and for what its masks' values mean.

Every pairing is checked when a video is read: frames numbered without a gap, a mask
for each scored frame and a frame for each mask, masks of the frames' size holding
values the layout defines (the first and last scored masks at once, the others as
they are read). Each fault is an error naming the file.
"""

from __future__ import annotations

import abc
import re
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from spot_framework.datasets.base import GroundTruth, declared_object_size, object_size_field
from spot_framework.datasets.loaders import IMAGE_SUFFIXES, ImageSequence
from spot_framework.errors import DataError, UsageError
from spot_framework.types import MOTION, OUTSIDE, SHADOW, STATIC, UNKNOWN, Frame


class LabelRule:
    """How a ground-truth mask's values read as CDnet's labels (0 static, 50 hard
    shadow, 85 outside the region of interest, 170 unknown motion, 255 motion).

    ``values`` maps each value a mask may hold to the CDnet label it stands for; a
    value not in it is an error naming the file and the values found. ``colour``
    says what a mask whose channels differ is: an error (``"error"``), or motion
    wherever it is not black (``"nonblack"``, for masks that colour each object)."""

    def __init__(self, values: dict[int, int], colour: str = "error", name: str = "") -> None:
        self.values = dict(values)
        self.colour = colour
        self.name = name
        self.table = np.zeros(256, np.uint8)
        self.defined = np.zeros(256, bool)
        for value, label in self.values.items():
            self.table[value], self.defined[value] = label, True
        self.identity = all(value == label for value, label in self.values.items())

    def describe(self) -> str:
        return ", ".join(str(v) for v in sorted(self.values))

    def read(self, path: Path, size: tuple[int, int] | None) -> np.ndarray:
        """The labels of the mask at ``path`` (a ``DataError`` naming the file when it is
        missing, of another size than ``size`` (height, width), in colour, or holds a
        value the rule does not define)."""
        data = np.fromfile(path, dtype=np.uint8) if path.is_file() else None
        image = None if data is None or data.size == 0 else cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
        if image is None:
            raise DataError(f"{path}: missing or unreadable ground-truth image")
        image = np.asarray(image)
        if image.dtype != np.uint8:
            raise DataError(f"{path}: a ground-truth mask of {image.dtype}; expected 8 bits")
        if size is not None and image.shape[:2] != size:
            raise DataError(
                f"{path}: the mask is {image.shape[1]}x{image.shape[0]}, the frames "
                f"{size[1]}x{size[0]}"
            )
        if image.ndim == 3:
            channels = image[..., :3]
            grey = channels[..., 0]
            if channels.shape[2] > 1 and not (
                np.array_equal(grey, channels[..., 1]) and np.array_equal(grey, channels[..., -1])
            ):
                if self.colour != "nonblack":
                    raise DataError(
                        f"{path}: a colour mask (its channels differ); ground truth is one "
                        "value a pixel (a masks: dataset takes colour=nonblack: every "
                        "pixel not black is motion)"
                    )
                return np.where(channels.any(axis=2), MOTION, 0).astype(np.uint8)
            image = np.ascontiguousarray(grey)
        found = np.bincount(image.ravel(), minlength=256) > 0
        undefined = found & ~self.defined
        if undefined.any():
            raise DataError(
                f"{path}: values {', '.join(str(v) for v in np.flatnonzero(undefined)[:8])} "
                f"are not labels of {self.name or 'the layout'} (it defines "
                f"{self.describe()}; the mask holds "
                f"{', '.join(str(v) for v in np.flatnonzero(found)[:12])})"
            )
        return image if self.identity else np.asarray(self.table[image.astype(np.uint8)])


CDNET_LABELS = LabelRule(
    {STATIC: STATIC, SHADOW: SHADOW, OUTSIDE: OUTSIDE, UNKNOWN: UNKNOWN, MOTION: MOTION},
    name="CDnet",
)
"""CDnet's five labels, read as they are."""


@dataclass
class PixelTruth:
    """A video's pixel-level ground truth: the mask of each frame (``masks``, by
    0-based frame index), the spatial ROI (``ROI.bmp``, non-zero inside), the temporal
    ROI (0-based, inclusive), and how the masks' values read as CDnet's labels."""

    folder: Path
    roi: np.ndarray | None
    first: int
    last: int
    masks: dict[int, Path] = field(default_factory=dict)
    rule: LabelRule = CDNET_LABELS
    size: tuple[int, int] | None = None
    start: int = 1
    """The file number of frame 0 (1 in CDnet, 0 in SBI2015)."""

    def scored(self, index: int) -> bool:
        """Whether frame ``index`` (0-based) is inside the temporal ROI."""
        return self.first <= index <= self.last

    def number(self, index: int) -> int:
        """The number frame ``index`` (0-based) has in the files' names."""
        return index + self.start

    def path(self, index: int) -> Path:
        """The mask of frame ``index`` (0-based)."""
        found = self.masks.get(index)
        return found if found is not None else self.folder / f"gt{self.number(index):06d}.png"

    def labels(self, index: int) -> np.ndarray:
        """The labels of frame ``index`` (0-based), as CDnet's."""
        return self.rule.read(self.path(index), self.size)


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
class MaskedSequence:
    """One video of frames and masks: every frame, its pixel truth, and boxes derived
    from it. ``scored_why`` says which frames are scored and why."""

    name: str
    category: str
    folder: Path
    paths: list[Path]
    pixel_truth: PixelTruth
    min_area: int = 25
    fps: float = 30.0
    max_target_size: float | None = None
    object_size: float | None = None
    scored_why: str = ""
    object_size_source: str | None = None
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
        labels = [self.pixel_truth.masks[i] for i in sorted(self.pixel_truth.masks)]
        extra = [self.folder / name for name in ("ROI.bmp", "temporalROI.txt")]
        return [*self.paths, *labels, *(path for path in extra if path.is_file())]


_NUMBER = re.compile(r"(\d+)$")


def numbered_files(folder: Path, pattern: str, what: str) -> dict[int, Path]:
    """The image files of ``folder`` whose names match the glob ``pattern``, by the
    number that ends each name's stem (``in000001.jpg``, ``Toscana_000005.png``,
    ``12.bmp``). A usage error names the folder when it holds none, and the files when
    two share a number or one has no number."""
    if not folder.is_dir():
        raise DataError(f"{folder}: no such folder of {what}")
    found: dict[int, Path] = {}
    for path in sorted(folder.glob(pattern)):
        if path.suffix.lower() not in IMAGE_SUFFIXES or path.name.startswith("."):
            continue
        match = _NUMBER.search(path.stem)
        if match is None:
            raise DataError(f"{path}: no frame number at the end of its name")
        number = int(match.group(1))
        if number in found:
            raise DataError(f"{path} and {found[number].name}: two {what} numbered {number}")
        found[number] = path
    if not found:
        raise DataError(f"{folder}: no {what} ({pattern}, an image with its frame number)")
    return found


def _listed(numbers: list[int], limit: int = 4) -> str:
    shown = ", ".join(str(n) for n in numbers[:limit])
    return shown + (f" and {len(numbers) - limit} more" if len(numbers) > limit else "")


def _temporal_roi(
    folder: Path, start: int, count: int, masked: list[int], requested: int | None
) -> tuple[int, int, str]:
    """The scored frames (0-based, inclusive) and why: ``temporalROI.txt``'s two frame
    numbers (in the files' own numbering) within the frames there; without it, every
    frame from the first to the last that has a mask."""
    roi_text = folder / "temporalROI.txt"
    if not roi_text.is_file():
        first, last = masked[0], masked[-1]
        return (
            first,
            last,
            (
                f"no temporalROI.txt: every frame with a mask is scored "
                f"({start + first}-{start + last})"
            ),
        )
    try:
        text = roi_text.read_text(encoding="utf-8")
        first_number, last_number = (int(v) for v in text.split()[:2])
    except (OSError, ValueError):
        raise DataError(f"{roi_text}: expected two frame numbers, e.g. '470 1700'") from None
    if not 0 <= first_number <= last_number:
        raise DataError(f"{roi_text}: frames {first_number} to {last_number} is not a range")
    there = f"frames {start}-{start + count - 1} are " + (
        f"read (frames={requested})" if requested is not None else "there"
    )
    first, last = first_number - start, last_number - start
    if first < 0:
        raise DataError(
            f"{roi_text}: frame {first_number} is before the first frame, {start} (the "
            "numbers are the files' own)"
        )
    if first > count - 1:
        raise DataError(
            f"{roi_text}: the temporal ROI {first_number}-{last_number} holds none of the "
            f"frames ({there}): nothing can be scored"
        )
    why = f"temporalROI.txt: {first_number}-{last_number}"
    if last > count - 1:
        scored = f"{first_number}-{start + count - 1}"
        if requested is None:
            warnings.warn(
                f"{roi_text}: the temporal ROI {first_number}-{last_number} runs past the "
                f"last frame ({there}): frames {scored} are scored",
                TemporalRoiWarning,
                stacklevel=3,
            )
        why += f", scored {scored} ({there})"
        last = count - 1
    return first, last, why


class TemporalRoiWarning(UserWarning):
    """A video's temporal ROI runs past its last frame: only the frames there are
    scored."""


def _spatial_roi(folder: Path, size: tuple[int, int]) -> np.ndarray | None:
    """``ROI.bmp`` on the frame's pixels. One larger than the frames that covers them
    (CDnet's own cameraJitter/traffic ships 352x240 for 320x240 frames) is read as
    CDnet's comparator reads it, at the frame's pixels from the top-left corner (said
    once); any other size is a data error naming it."""
    path = folder / "ROI.bmp"
    if not path.is_file():
        return None
    data = np.fromfile(path, dtype=np.uint8)
    roi = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE) if data.size else None
    if roi is None:
        raise DataError(f"{path}: unreadable image")
    height, width = size
    if roi.shape == size:
        return np.asarray(roi)
    if roi.shape[0] >= height and roi.shape[1] >= width:
        warnings.warn(
            f"{path}: {roi.shape[1]}x{roi.shape[0]} for {width}x{height} frames; read at "
            "the frame's pixels from its top-left corner, as CDnet's comparator reads it",
            RoiSizeWarning,
            stacklevel=3,
        )
        return np.ascontiguousarray(roi[:height, :width])
    raise DataError(
        f"{path}: {roi.shape[1]}x{roi.shape[0]}, smaller than the frames ({width}x{height})"
    )


class RoiSizeWarning(UserWarning):
    """A video's ``ROI.bmp`` is larger than its frames and is read on their pixels."""


@dataclass(frozen=True)
class Layout:
    """Where a video folder keeps its frames and masks, and what its masks' values
    mean."""

    frames: str = "input"
    masks: str = "groundtruth"
    frame_names: str = "*"
    mask_names: str = "*"
    rule: LabelRule = CDNET_LABELS


_PNG = b"\x89PNG\r\n\x1a\n"


def _check_png_size(path: Path, size: tuple[int, int]) -> None:
    """A data error naming a PNG mask whose header gives another size than the frames'
    ``(height, width)`` (24 bytes read; another format is checked when it is read)."""
    if path.suffix.lower() != ".png":
        return
    try:
        with open(path, "rb") as handle:
            header = handle.read(24)
    except OSError:
        raise DataError(f"{path}: missing or unreadable ground-truth image") from None
    if len(header) < 24 or not header.startswith(_PNG):
        return  # not a PNG after all: read (and judged) in full later
    width, height = int.from_bytes(header[16:20], "big"), int.from_bytes(header[20:24], "big")
    if (height, width) != size:
        raise DataError(f"{path}: the mask is {width}x{height}, the frames {size[1]}x{size[0]}")


def read_video(
    folder: Path,
    category: str,
    layout: Layout,
    *,
    min_area: int,
    fps: float,
    frames: int | None,
    object_size: float | None,
) -> MaskedSequence:
    """One video folder read as ``layout`` says, every pairing checked: frames
    numbered without a gap, a mask for each scored frame and a frame for each mask, the
    masks the frames' size (the first and last here; each when read)."""
    inputs = numbered_files(folder / layout.frames, layout.frame_names, "frames")
    start = min(inputs)
    gaps = [n for n in range(start, max(inputs) + 1) if n not in inputs]
    if gaps:
        raise DataError(
            f"{folder / layout.frames}: frames {_listed(gaps)} are missing (frames are "
            f"numbered {start}-{max(inputs)})"
        )
    masks = numbered_files(folder / layout.masks, layout.mask_names, "masks")
    orphans = sorted(n for n in masks if n not in inputs)
    if orphans:
        raise DataError(
            f"{masks[orphans[0]]}: a mask without a frame (masks numbered "
            f"{_listed(orphans)} have no frame in {folder / layout.frames})"
        )
    paths = [inputs[n] for n in sorted(inputs)]
    if frames is not None:
        paths = paths[:frames]
    indices = {n - start: path for n, path in masks.items() if n - start < len(paths)}
    if not indices:
        raise DataError(
            f"{folder / layout.masks}: no mask for any of the frames read "
            f"({start}-{start + len(paths) - 1})"
        )
    first, last, why = _temporal_roi(folder, start, len(paths), sorted(indices), frames)
    missing = [start + i for i in range(first, last + 1) if i not in indices]
    if missing:
        raise DataError(
            f"{folder / layout.masks}: no mask for frames {_listed(missing)}, inside the "
            f"scored frames ({why})"
        )
    size = ImageSequence(folder.name, paths).size
    truth = PixelTruth(
        folder / layout.masks,
        _spatial_roi(folder, size),
        first,
        last,
        indices,
        layout.rule,
        size,
        start,
    )
    for index in range(first, last + 1):  # every PNG mask's size, from its header alone
        _check_png_size(indices[index], size)
    for index in (first, last):  # the commonest faults, before any work
        truth.labels(index)
    return MaskedSequence(
        folder.name,
        category,
        folder,
        paths,
        truth,
        min_area,
        fps,
        object_size=object_size,
        scored_why=why,
        object_size_source="given" if object_size else None,
        _size=size,
    )


def _chosen(text: str | None) -> set[str] | None:
    return None if text is None else {v.strip() for v in text.split(";") if v.strip()}


def find_videos(
    root: Path,
    is_video: Callable[[Path], bool],
    categories: str | None,
    videos: str | None,
    lone_category: str,
    what: str,
) -> list[tuple[str, Path]]:
    """``(category, folder)`` of every video under ``root`` (the whole dataset, one
    category's folder or one video's folder) the two filters choose, in order; a usage
    error names what matched nothing and lists what was found."""
    if is_video(root):
        found = [(lone_category, root)]
    elif any(is_video(child) for child in root.iterdir() if child.is_dir()):
        found = [(root.name, v) for v in sorted(root.iterdir()) if is_video(v)]
    else:
        found = [
            (category.name, v)
            for category in sorted(root.iterdir())
            if category.is_dir()
            for v in sorted(category.iterdir())
            if v.is_dir() and is_video(v)
        ]
    if not found:
        raise UsageError(f"{root}: no {what} found")
    wanted_categories, wanted_videos = _chosen(categories), _chosen(videos)
    for wanted, have, option in (
        (wanted_categories, {c for c, _ in found}, "categories"),
        (wanted_videos, {v.name for _, v in found}, "videos"),
    ):
        unknown = sorted((wanted or set()) - have)
        if unknown:
            raise UsageError(
                f"{root}: {option}={';'.join(unknown)} names none of those found "
                f"({', '.join(sorted(have))})"
            )
    chosen = [
        (c, v)
        for c, v in found
        if (wanted_categories is None or c in wanted_categories)
        and (wanted_videos is None or v.name in wanted_videos)
    ]
    if not chosen:
        raise UsageError(f"{root}: no {what} matches both categories= and videos=")
    return chosen


class MasksOptions(BaseModel):
    """Options of the ``masks`` dataset kind: a folder of frames and a folder of masks
    per video, paired by the number that ends each file's name."""

    model_config = ConfigDict(extra="forbid")

    frames_folder: str = Field("input", description="each video's folder of frames")
    masks_folder: str = Field("groundtruth", description="each video's folder of masks")
    frame_names: str = Field("*", description="glob of the frames' names, e.g. 'in*.jpg'")
    mask_names: str = Field("*", description="glob of the masks' names, e.g. 'gt*.png'")
    foreground: str = Field(
        "255", description="the masks' foreground values, ';'-separated (e.g. 1, or 1;2;3)"
    )
    unknown: str = Field(
        "", description="values never counted (object outlines, e.g. 170), ';'-separated"
    )
    colour: str = Field(
        "error",
        pattern="^(error|nonblack)$",
        description="a mask in colour: an error, or 'nonblack' (every pixel not black is "
        "foreground)",
    )
    categories: str | None = Field(None, description="categories to read, ';'-separated")
    videos: str | None = Field(None, description="videos to read, ';'-separated (default: all)")
    min_area: int = Field(
        25, ge=1, description="smallest ground-truth object kept as a box, in pixels"
    )
    frames: int | None = Field(None, ge=1, description="read only the first N frames")
    fps: float = Field(30.0, gt=0, description="frame rate")
    object_size: float | None = object_size_field("none")


def _values(text: str, option: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(";") if v.strip()]
    except ValueError:
        message = f"masks: {option}={text!r}: expected values 0-255, ';'-separated"
        raise UsageError(message) from None
    if any(not 0 <= v <= 255 for v in values):
        raise UsageError(f"masks: {option}={text!r}: values are 0-255")
    return values


def masks_rule(options: MasksOptions) -> LabelRule:
    """The label rule of a ``masks`` dataset: 0 background, its foreground values
    motion, its unknown values never counted."""
    foreground = _values(options.foreground, "foreground")
    unknown = _values(options.unknown, "unknown")
    if not foreground:
        raise UsageError("masks: foreground= names no value")
    clash = sorted({0, *unknown} & set(foreground)) or sorted({0} & set(unknown))
    if clash:
        raise UsageError(
            f"masks: value {clash[0]} is given two meanings (0 is background; foreground= "
            "and unknown= must not share a value)"
        )
    values = {STATIC: STATIC, **{v: UNKNOWN for v in unknown}, **{v: MOTION for v in foreground}}
    if options.colour == "nonblack":
        values = {v: values.get(v, MOTION) for v in range(256)}
    return LabelRule(values, options.colour, name="this masks: dataset")


@dataclass
class VideoFolders(abc.ABC):
    """Videos of frames and masks under a root: a dataset kind says which folders are
    videos (:meth:`videos`) and how they are laid out (:attr:`layout`). The videos are
    read and checked once, on the first call of :meth:`sequences`, and kept."""

    root: Path
    options: Any
    _read: list[MaskedSequence] | None = field(default=None, repr=False, compare=False)

    @abc.abstractmethod
    def videos(self) -> list[tuple[str, Path]]:
        """``(category, folder)`` of every video chosen."""

    @property
    def layout(self) -> Layout:
        return Layout()

    def sequences(self) -> Iterator[MaskedSequence]:
        if self._read is None:
            self._read = list(read_videos(self.videos(), self.layout, self.options))
        return iter(self._read)


@dataclass
class MasksDataset(VideoFolders):
    """Videos of frames and masks under a root, read as ``options`` say."""

    options: MasksOptions

    @property
    def name(self) -> str:
        return f"masks:{self.root}"

    @property
    def layout(self) -> Layout:
        o = self.options
        return Layout(o.frames_folder, o.masks_folder, o.frame_names, o.mask_names, masks_rule(o))

    def _is_video(self, folder: Path) -> bool:
        return (folder / self.options.frames_folder).is_dir() and (
            folder / self.options.masks_folder
        ).is_dir()

    def videos(self) -> list[tuple[str, Path]]:
        o = self.options
        return find_videos(
            self.root,
            self._is_video,
            o.categories,
            o.videos,
            self.root.parent.name,
            f"video (a folder with {o.frames_folder}/ and {o.masks_folder}/)",
        )


def read_videos(
    videos: list[tuple[str, Path]], layout: Layout, options: Any
) -> Iterator[MaskedSequence]:
    """Each ``(category, folder)`` read as ``layout`` says, with a kind's options'
    ``min_area``, ``fps``, ``frames`` and ``object_size``."""
    for category, folder in videos:
        yield read_video(
            folder,
            category,
            layout,
            min_area=options.min_area,
            fps=options.fps,
            frames=options.frames,
            object_size=declared_object_size(options.object_size, None),
        )


DatasetT = TypeVar("DatasetT", bound=VideoFolders)


def open_checked(
    kind: str,
    argument: str | None,
    options: dict[str, str],
    model: type[BaseModel],
    example: str,
    make: Callable[[Path, Any], DatasetT],
) -> DatasetT:
    """A kind's dataset at the path it was given, every video read once: a fault in
    the layout is a usage error now, before any work, not in a cell."""
    from spot_framework.datasets.loaders import path_and_options

    root, parsed = path_and_options(kind, argument, options, model, example)
    if not root.is_dir():
        raise UsageError(f"{kind}: {root} is not a folder")
    dataset = make(root, parsed)
    dataset.sequences()  # every video read and checked now, and kept for the run
    return dataset


def open_masks(argument: str | None, options: dict[str, str]) -> MasksDataset:
    example = "masks:/data/lab:foreground=1"
    return open_checked("masks", argument, options, MasksOptions, example, MasksDataset)
