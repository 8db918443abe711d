"""Loaders for data as its owners distribute it: VISO, MOTChallenge, CVAT, video, images.

Spec syntax (see :mod:`spot_framework.datasets.base`)::

    viso:/data/VISO                        every car video of a VISO root
    viso:/data/VISO:videos=thesis          car/003..009, the thesis's "Video 1..7"
    viso:/data/VISO:videos=test            002, 003, 005, 006, 008, 009, 010
    viso:/data/VISO:videos=003-005,class=car
    viso:/data/VISO/mot/car/003            one sequence directory
    mot:/data/MOT17/train                  a MOTChallenge split (or one sequence)
    cvat:/data/baboons:thesis=true         CVAT XML + video or frames
    video:clip.mp4                         any file OpenCV reads (no ground truth)
    images:/data/frames                    sorted image files (no ground truth)

Common options: ``on_error=stop|skip`` (an unreadable frame stops the run, or is
skipped with a warning; never a silent gap), ``max_size=PX`` (scoring default).
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, TypeVar

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from spot_framework.datasets.base import (
    VISO_OBJECT_SIZE,
    GroundTruth,
    announce_default_size,
    declared_object_size,
    object_size_field,
    object_size_source,
)
from spot_framework.datasets.mot import SeqInfo, read_mot_file, read_seqinfo
from spot_framework.errors import DataError, UsageError
from spot_framework.types import Frame

IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".ppm", ".pgm", ".webp"}
VIDEO_SUFFIXES = {
    ".mp4", ".m4v", ".mov", ".avi", ".mkv", ".webm", ".mpg", ".mpeg", ".ts", ".mts",
    ".m2ts", ".wmv", ".flv", ".3gp", ".ogv", ".mxf", ".y4m", ".h264", ".h265", ".hevc",
}  # fmt: skip
THESIS_VIDEOS = ("003", "004", "005", "006", "007", "008", "009")
TEST_VIDEOS = ("002", "003", "005", "006", "008", "009", "010")


class FrameReadWarning(UserWarning):
    """A frame could not be read and was skipped (``on_error=skip``)."""


class LoaderOptions(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    on_error: Literal["stop", "skip"] = Field(
        "stop", description="an unreadable frame stops the run, or is skipped with a warning"
    )
    max_size: float | None = Field(None, gt=0, description="scoring max target size, px")
    object_size: float | None = object_size_field()


class VisoOptions(LoaderOptions):
    videos: str | None = Field(
        None, description="'thesis', 'test', a range '003-009' or a list '3;5;8'"
    )
    # 'class' is a Python keyword: the option is spelt class=..., the field cls
    cls: str = Field("car", alias="class", description="VISO class folder under mot/")


OptionsT = TypeVar("OptionsT", bound=BaseModel)


def _parse(model: type[BaseModel], kind: str, options: dict[str, str]) -> BaseModel:
    from spot_framework.datasets.synthetic import parse_options

    return parse_options(model, kind, options)


def path_and_options(
    kind: str,
    argument: str | None,
    options: dict[str, str],
    model: type[OptionsT],
    example: str,
) -> tuple[Path, OptionsT]:
    """The path a loader was given (a usage error when missing) and its validated options."""
    if not argument:
        raise UsageError(f"{kind} needs a path: {example}")
    parsed = _parse(model, kind, options)
    assert isinstance(parsed, model)
    return Path(argument), parsed


@dataclass
class ImageSequence:
    """Frames from sorted image files, read one at a time."""

    name: str
    paths: list[Path]
    fps: float = 10.0
    ground_truth: GroundTruth | None = None
    max_target_size: float | None = None
    object_size: float | None = None
    object_size_source: str | None = None
    """Where ``object_size`` comes from (``given``, the kind's default), if declared."""
    on_error: str = "stop"
    truth_files: list[Path] = field(default_factory=list)
    """The files the ground truth was read from (part of the data's fingerprint)."""
    _size: tuple[int, int] | None = field(default=None, repr=False)

    def source_files(self) -> list[Path]:
        """Every file the sequence's frames and ground truth come from."""
        return [*self.paths, *self.truth_files]

    @property
    def num_frames(self) -> int:
        return len(self.paths)

    @property
    def size(self) -> tuple[int, int]:
        if self._size is None:
            first = self._read(self.paths[0])
            if first is None:
                raise DataError(f"{self.paths[0]}: unreadable or truncated image")
            self._size = (int(first.shape[0]), int(first.shape[1]))
        return self._size

    @staticmethod
    def _read(path: Path) -> np.ndarray | None:
        data = np.fromfile(path, dtype=np.uint8) if path.exists() else None
        if data is None or data.size == 0:
            return None
        image = cv2.imdecode(data, cv2.IMREAD_COLOR)
        return None if image is None else np.asarray(image)

    def frames(self) -> Iterator[Frame]:
        expected = None
        for index, path in enumerate(self.paths):
            image = self._read(path)
            if image is None:
                message = f"{path}: unreadable or truncated image (frame {index + 1})"
                if self.on_error == "stop":
                    raise DataError(message + "; use on_error=skip to skip such frames")
                warnings.warn(message + ": skipped", FrameReadWarning, stacklevel=2)
                continue
            if expected is None:
                expected = image.shape[:2]
            elif image.shape[:2] != expected:
                raise DataError(
                    f"{path}: frame {index + 1} is {image.shape[1]}x{image.shape[0]}, "
                    f"the sequence's first frame {expected[1]}x{expected[0]}"
                )
            yield Frame(index=index, image=image, timestamp=index / self.fps)


@dataclass
class VideoSequence:
    """Frames decoded from a video file, one at a time."""

    name: str
    path: Path
    ground_truth: GroundTruth | None = None
    max_target_size: float | None = None
    object_size: float | None = None
    object_size_source: str | None = None
    on_error: str = "stop"
    first: int = 0
    count: int | None = None
    truth_files: list[Path] = field(default_factory=list)
    """The files the ground truth was read from (part of the data's fingerprint)."""

    def source_files(self) -> list[Path]:
        """Every file the sequence's frames and ground truth come from."""
        return [self.path, *self.truth_files]

    def __post_init__(self) -> None:
        capture = cv2.VideoCapture(str(self.path))
        if not capture.isOpened():
            raise DataError(f"{self.path}: OpenCV cannot open this video")
        self._frames = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        self._fps = float(capture.get(cv2.CAP_PROP_FPS)) or 10.0
        self._size = (
            int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT)),
            int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)),
        )
        capture.release()
        if self._frames <= 0 or min(self._size) <= 0:
            raise DataError(
                f"{self.path}: OpenCV opens it but reads {self._frames} frames of "
                f"{self._size[1]}x{self._size[0]}: not a video it can decode"
            )

    @property
    def num_frames(self) -> int:
        available = max(self._frames - self.first, 0)
        return available if self.count is None else min(self.count, available)

    @property
    def size(self) -> tuple[int, int]:
        return self._size

    @property
    def fps(self) -> float:
        return self._fps

    def frames(self) -> Iterator[Frame]:
        capture = cv2.VideoCapture(str(self.path))
        try:
            if self.first:
                capture.set(cv2.CAP_PROP_POS_FRAMES, self.first)
            for index in range(self.num_frames):
                ok, image = capture.read()
                if not ok:
                    message = f"{self.path}: frame {self.first + index + 1} cannot be decoded"
                    if self.on_error == "stop":
                        raise DataError(message + "; use on_error=skip to skip such frames")
                    warnings.warn(message + ": skipped", FrameReadWarning, stacklevel=2)
                    continue
                yield Frame(index=index, image=image, timestamp=index / self.fps)
        finally:
            capture.release()


def natural_key(path: Path) -> tuple[Any, ...]:
    """A file name's sort key with its numbers compared as numbers: ``2.jpg`` before
    ``10.jpg``, as zero-padded names sort anyway."""
    parts = re.split(r"(\d+)", path.name)
    return tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in parts)


def images_in(folder: Path) -> list[Path]:
    """The images of a folder in frame order (numbers in their names compared as
    numbers, so ``1.jpg ... 30.jpg`` are read 1, 2, ... and not 1, 10, 11, ...)."""
    if not folder.is_dir():
        raise DataError(f"{folder}: no such folder")
    images = [p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES]
    paths = sorted(images, key=natural_key)
    if not paths:
        raise DataError(f"{folder}: no images ({', '.join(sorted(IMAGE_SUFFIXES))}) in this folder")
    return paths


def _seqinfo(directory: Path) -> SeqInfo | None:
    """The folder's checked ``seqinfo.ini``, or None when it has none."""
    info = read_seqinfo(directory)
    return info if info.path is not None else None


def mot_sequence(
    directory: Path,
    *,
    options: LoaderOptions,
    default_max_size: float | None,
    name: str,
    default_object_size: float | None = None,
) -> ImageSequence:
    """A MOTChallenge-layout sequence: ``seqinfo.ini``, ``img1/`` (or imDir), ``gt/gt.txt``."""
    info = read_seqinfo(directory)
    candidates = [info.imdir] if info.imdir else ["img1", "img"]
    if info.imdir:
        try:
            inside = (directory / info.imdir).resolve().is_relative_to(directory.resolve())
        except (RuntimeError, OSError) as error:  # a symlink loop, say
            raise DataError(f"{directory / info.imdir}: cannot be read: {error}") from None
        if not inside:
            raise DataError(
                f"{info.path}: imDir {info.imdir!r} leads out of the sequence's own folder; "
                "it must name a folder inside it (e.g. img1)"
            )
    try:
        folder = next((directory / c for c in candidates if (directory / c).is_dir()), None)
    except OSError as error:
        raise DataError(f"{directory}: cannot be read: {error}") from None
    if folder is None:
        raise DataError(f"{directory}: no image folder ({' or '.join(candidates)})")
    paths = images_in(folder)
    if info.length is not None and info.length != len(paths):
        raise DataError(
            f"{info.path}: seqLength = {info.length}, but {folder} has {len(paths)} images"
        )
    sequence = ImageSequence(
        name,
        paths,
        fps=info.frame_rate or 10.0,
        on_error=options.on_error,
        max_target_size=options.max_size or default_max_size,
        object_size=declared_object_size(options.object_size, default_object_size),
        object_size_source=object_size_source(
            options.object_size, default_object_size, "viso's default (VISO's cars)"
        ),
    )
    if options.object_size is None and default_object_size is not None:
        announce_default_size("viso", default_object_size, "VISO's cars")
    if info.width is not None or info.height is not None:
        height, width = sequence.size
        if (info.height or height, info.width or width) != (height, width):
            raise DataError(
                f"{info.path}: imWidth x imHeight = {info.width} x {info.height}, but the "
                f"images are {width} x {height} ({paths[0]})"
            )
    gt = directory / "gt" / "gt.txt"
    if info.path is not None:
        sequence.truth_files.append(info.path)
    if gt.is_file():
        sequence.ground_truth = read_mot_file(gt, num_frames=len(paths), frame_size=sequence.size)
        sequence.truth_files.append(gt)
    return sequence


@dataclass
class FolderDataset:
    """Sequences found under a folder by a loader."""

    name: str
    found: list[ImageSequence | VideoSequence]

    def sequences(self) -> Iterator[ImageSequence | VideoSequence]:
        yield from self.found


def _select_videos(selection: str | None, available: list[str]) -> list[str]:
    if selection is None:
        return available
    if selection == "thesis":
        wanted = list(THESIS_VIDEOS)
    elif selection == "test":
        wanted = list(TEST_VIDEOS)
    elif re.fullmatch(r"\d+-\d+", selection):
        lo, hi = (int(v) for v in selection.split("-"))
        wanted = [f"{v:03d}" for v in range(lo, hi + 1)]
    else:
        wanted = [f"{int(v):03d}" for v in re.split(r"[;+ ]", selection) if v]
    missing = [w for w in wanted if w not in available]
    if missing:
        raise UsageError(
            f"VISO videos {', '.join(missing)} are not in this root; it has "
            f"{', '.join(available) or 'none'}"
        )
    return wanted


def open_viso(argument: str | None, options: dict[str, str]) -> FolderDataset:
    """``viso:PATH``: a VISO root (``mot/<class>/<NNN>``) or one sequence directory."""
    root, parsed = path_and_options(
        "viso", argument, options, VisoOptions, "viso:/data/VISO or viso:/data/VISO/mot/car/003"
    )
    if not root.exists():
        raise DataError(f"{root}: no such VISO folder")
    if (root / "gt").is_dir() or _seqinfo(root) or (root / "img").is_dir():
        found = [
            mot_sequence(
                root,
                options=parsed,
                default_max_size=35.0,
                name=root.name,
                default_object_size=VISO_OBJECT_SIZE,
            )
        ]
        return FolderDataset(f"viso:{root}", list(found))
    base = root / "mot" / parsed.cls if (root / "mot").is_dir() else root
    if not base.is_dir():
        raise DataError(f"{base}: no such folder (a VISO root has mot/{parsed.cls}/NNN)")
    folders = sorted(p for p in base.iterdir() if p.is_dir())
    hidden = [p.name for p in folders if p.name.startswith(".")]
    if hidden:  # .ipynb_checkpoints and the like are not videos
        warnings.warn(f"{base}: skipped hidden folders {', '.join(hidden)}", stacklevel=2)
    available = [p.name for p in folders if not p.name.startswith(".")]
    if not available:
        raise DataError(
            f"{base}: no video folders; a VISO root holds mot/{parsed.cls}/NNN/ with img/ "
            "and gt/gt.txt in each (or give one sequence folder)"
        )
    chosen = _select_videos(parsed.videos, available)
    found = [
        mot_sequence(
            base / v,
            options=parsed,
            default_max_size=35.0,
            name=f"{parsed.cls}-{v}",
            default_object_size=VISO_OBJECT_SIZE,
        )
        for v in chosen
    ]
    return FolderDataset(f"viso:{root}", list(found))


def open_mot(argument: str | None, options: dict[str, str]) -> FolderDataset:
    """``mot:PATH``: a MOTChallenge split folder, or one sequence folder."""
    root, parsed = path_and_options(
        "mot", argument, options, LoaderOptions, "mot:/data/MOT17/train"
    )
    if not root.is_dir():
        raise DataError(f"{root}: no such folder")
    if _seqinfo(root) or (root / "img1").is_dir():
        directories = [root]
    else:
        directories = sorted(
            p for p in root.iterdir() if p.is_dir() and (_seqinfo(p) or (p / "img1").is_dir())
        )
        if not directories:
            raise DataError(f"{root}: no MOTChallenge sequences (folders with seqinfo.ini/img1)")
    found = [
        mot_sequence(d, options=parsed, default_max_size=None, name=d.name) for d in directories
    ]
    return FolderDataset(f"mot:{root}", list(found))


def open_images(argument: str | None, options: dict[str, str]) -> FolderDataset:
    """``images:DIR``: sorted image files, no ground truth."""
    folder, parsed = path_and_options(
        "images", argument, options, LoaderOptions, "images:/data/frames"
    )
    sequence = ImageSequence(
        folder.name,
        images_in(folder),
        on_error=parsed.on_error,
        max_target_size=parsed.max_size,
        object_size=declared_object_size(parsed.object_size, None),
        object_size_source=object_size_source(parsed.object_size, None, ""),
    )
    return FolderDataset(f"images:{folder}", [sequence])


def open_video(argument: str | None, options: dict[str, str]) -> FolderDataset:
    """``video:FILE``: any video OpenCV reads, no ground truth."""
    path, parsed = path_and_options("video", argument, options, LoaderOptions, "video:clip.mp4")
    if not path.is_file():
        raise DataError(f"{path}: no such video file")
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        # FFmpeg opens almost anything (a text file becomes a rendering of its text)
        kind = "an image: use images:FOLDER" if path.suffix.lower() in IMAGE_SUFFIXES else ""
        raise DataError(
            f"{path}: not a video file{' (' + kind + ')' if kind else ''}; video: reads "
            f"{', '.join(sorted(VIDEO_SUFFIXES))}"
        )
    sequence = VideoSequence(
        path.stem,
        path,
        on_error=parsed.on_error,
        max_target_size=parsed.max_size,
        object_size=declared_object_size(parsed.object_size, None),
        object_size_source=object_size_source(parsed.object_size, None, ""),
    )
    return FolderDataset(f"video:{path}", [sequence])
