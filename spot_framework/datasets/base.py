"""Datasets and sequences: what every loader and scene generator provides.

A *dataset spec* names a dataset on the command line::

    KIND[:ARGUMENT][:key=value,key=value...]

``KIND`` is a registered dataset kind (``synthetic-viso``, ``viso``, ``mot`` ...),
``ARGUMENT`` is usually a path, and the last part, when it contains ``=``, holds the
options: ``synthetic-viso:frames=200,seed=3`` or ``viso:/data/VISO:videos=003-009``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from pydantic import Field

from spot_framework.specs import parse_dataset
from spot_framework.types import FloatArray, Frame, IntArray, Tracks


@dataclass(frozen=True)
class GroundTruth:
    """Ground-truth boxes of one sequence, with track ids.

    Attributes
    ----------
    frames : ndarray, shape (N,), dtype int64
        0-based frame index of each box.
    ids : ndarray, shape (N,), dtype int64
        Track id of each box.
    xyxy : ndarray, shape (N, 4), dtype float64
        The boxes.
    num_frames : int
        Length of the sequence (frames without boxes count too).
    """

    frames: IntArray
    ids: IntArray
    xyxy: FloatArray
    num_frames: int

    def __post_init__(self) -> None:
        order = np.lexsort((self.ids, self.frames))
        object.__setattr__(self, "frames", np.asarray(self.frames, dtype=np.int64)[order])
        object.__setattr__(self, "ids", np.asarray(self.ids, dtype=np.int64)[order])
        object.__setattr__(
            self, "xyxy", np.asarray(self.xyxy, dtype=np.float64).reshape(-1, 4)[order]
        )

    def __len__(self) -> int:
        return int(self.frames.shape[0])

    def for_frame(self, index: int) -> Tracks:
        """The ground-truth boxes of frame ``index`` (0-based)."""
        if not 0 <= index < self.num_frames:
            return Tracks.empty()
        # looked up, not tabulated: memory follows the rows, not the last frame number
        lo, hi = np.searchsorted(self.frames, [index, index + 1]).tolist()
        return Tracks(self.xyxy[lo:hi], self.ids[lo:hi])

    @property
    def frames_with_boxes(self) -> IntArray:
        """The 0-based indices of the frames that have at least one box, in order."""
        return np.unique(self.frames)

    @property
    def track_ids(self) -> IntArray:
        return np.unique(self.ids)

    @classmethod
    def empty(cls, num_frames: int) -> GroundTruth:
        return cls(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 4)), num_frames)


OBJECT_SIZE_HELP = (
    "the objects' typical size, px (the side of a square of their area): the methods' "
    "[scale] values follow it; 0: none (their values as written); auto: estimated from "
    "the video's first frames (the default where a kind declares none)"
)
"""The help of every dataset kind's ``object_size`` option."""

VISO_OBJECT_SIZE = 5.3
"""VISO's typical car, px: the median side of a square of a box's area over the 53,532
boxes of the project's three real VISO ground-truth files (car-001, test-002, test-008;
quartiles 4.5 and 6.5), computed once, offline (never from a run's ground truth)."""

BABOON_OBJECT_SIZE = 24.0
"""The baboon footage's typical animal, px (about 25 x 23, as the baboon layout's
synthetic imitation draws them)."""


def object_size_field(default: str = "") -> Any:
    """The ``object_size`` option of a dataset kind's options model; ``default`` says
    what holds when it is not given (e.g. "the preset's")."""
    help_text = OBJECT_SIZE_HELP + (f" (default: {default})" if default else "")
    return Field(None, ge=0, le=10_000, allow_inf_nan=False, description=help_text)


class ObjectSizeWarning(UserWarning):
    """A dataset kind's default object size was applied (say it once: footage of
    other objects in that kind's layout gets it too)."""


def object_size_source(given: float | None, default: float | None, default_name: str) -> str | None:
    """Where a sequence's object size comes from: ``"given"`` (its ``object_size``
    option), ``default_name`` (its kind's default, e.g. ``"viso's default (VISO's
    cars)"``), or ``None`` (none declared)."""
    if given is not None:
        return "given" if given else None
    return default_name if default is not None else None


def announce_default_size(kind: str, size: float, what: str) -> None:
    """Say once that ``kind``'s default object size was applied: right for that
    dataset's own videos, wrong for other footage put in its layout."""
    import warnings

    warnings.warn(
        f"{kind}: the objects are taken as {size:g} px ({what}, the kind's default); "
        f"for footage of other objects give {kind}:...:object_size=PX, or object_size=0 "
        "for none",
        ObjectSizeWarning,
        stacklevel=3,
    )


def declared_object_size(given: float | None, default: float | None) -> float | None:
    """The object size a dataset declares: ``given`` as its ``object_size`` option
    (0: none), else its kind's ``default``."""
    if given is None:
        return default
    return float(given) or None


@runtime_checkable
class Sequence(Protocol):
    """One video: frames read lazily, and ground truth when it has one.

    A sequence may also declare ``object_size`` (px, or ``None``): its objects' typical
    size, a dataset-level prior the methods' ``[scale]`` values follow. It is never
    read from the ground truth.
    """

    @property
    def name(self) -> str:
        """Unique within its dataset."""
        ...

    @property
    def num_frames(self) -> int: ...

    @property
    def size(self) -> tuple[int, int]:
        """``(height, width)`` in pixels."""
        ...

    @property
    def fps(self) -> float: ...

    @property
    def ground_truth(self) -> GroundTruth | None:
        """Per-frame boxes with ids, or ``None`` for a sequence without labels."""
        ...

    @property
    def max_target_size(self) -> float | None:
        """Scoring default: detections wider or taller than this are false positives."""
        ...

    def frames(self) -> Iterator[Frame]:
        """Yield the frames in order, one at a time."""
        ...


@runtime_checkable
class Dataset(Protocol):
    """A named collection of sequences."""

    @property
    def name(self) -> str: ...

    def sequences(self) -> Iterator[Sequence]:
        """Yield the sequences; each reads its frames only when iterated."""
        ...


@dataclass(frozen=True)
class DatasetSpec:
    """A parsed dataset spec string."""

    kind: str
    argument: str | None
    options: dict[str, str]

    @classmethod
    def parse(cls, text: str) -> DatasetSpec:
        """Split ``KIND[:ARGUMENT][:key=value,...]`` into its parts (the grammar:
        :mod:`spot_framework.specs`)."""
        return cls(*parse_dataset(text))


def data_fingerprint(sequence: Any) -> str:
    """What a sequence's data is, beyond its spec: each source file's absolute path,
    size and modification time, hashed (empty for a rendered scene, which its spec
    determines). A cell's key includes it: an edited gt.txt, other frames, or a
    relative path run from another folder is another cell, never an old score."""
    files = getattr(sequence, "source_files", None)
    paths = files() if files is not None else []
    if not paths:
        return ""
    import hashlib

    digest = hashlib.sha256()
    for path in paths:
        try:
            stat = path.stat()
        except OSError:  # gone since it was listed: that, too, is another input
            digest.update(f"{path.resolve()}\0missing\n".encode())
            continue
        digest.update(f"{path.resolve()}\0{stat.st_size}\0{stat.st_mtime_ns}\n".encode())
    return digest.hexdigest()[:16]


def has_ground_truth(sequence: Sequence) -> bool:
    """Whether a sequence can be scored: it has boxes, or pixel labels (which give
    boxes too), without reading either when it can be told otherwise."""
    return getattr(sequence, "pixel_truth", None) is not None or (sequence.ground_truth is not None)
