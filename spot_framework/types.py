"""Per-frame values passed between stages.

Small frozen dataclasses of numpy arrays, validated once at construction, in the
manner of supervision's ``Detections``. They stay out of pydantic: they are built
for every frame, on the hot path.

Coordinates are pixels, ``x`` to the right and ``y`` down, with the origin at the
top-left corner of the top-left pixel. Boxes are ``xyxy``: ``(x1, y1, x2, y2)``, the
right and bottom edges exclusive, so a single pixel at column 3, row 5 is
``(3, 5, 4, 6)`` and the width is ``x2 - x1`` (as in MOTChallenge's ``x, y, w, h``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]
ImageArray = npt.NDArray[Any]

STATIC, SHADOW, OUTSIDE, UNKNOWN, MOTION = 0, 50, 85, 170, 255
"""The labels of a pixel-truth frame (CDnet's, the framework's convention): a dataset
decodes its masks into them, the pixel measures count them."""


def _as_boxes(boxes: Any, what: str) -> FloatArray:
    array = np.asarray(boxes, dtype=np.float64)
    if array.size == 0:
        return np.zeros((0, 4), dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 4:
        raise ValueError(f"{what}: boxes must have shape (N, 4) xyxy, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{what}: boxes must be finite")
    if np.any(array[:, 2] < array[:, 0]) or np.any(array[:, 3] < array[:, 1]):
        raise ValueError(f"{what}: boxes must satisfy x2 >= x1 and y2 >= y1")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, slots=True)
class Frame:
    """One video frame.

    Attributes
    ----------
    index : int
        0-based position of the frame in its sequence.
    image : ndarray, shape (H, W) or (H, W, 3), dtype uint8
        The pixels; colour images are BGR, as OpenCV reads them.
    timestamp : float
        Seconds since the start of the sequence.
    """

    index: int
    image: ImageArray
    timestamp: float = 0.0

    def __post_init__(self) -> None:
        image = self.image
        if not isinstance(image, np.ndarray):
            raise TypeError(f"Frame {self.index}: image must be a numpy array")
        if image.dtype != np.uint8:
            raise ValueError(f"Frame {self.index}: image dtype must be uint8, got {image.dtype}")
        if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] in (1, 3, 4))):
            raise ValueError(
                f"Frame {self.index}: image must be (H, W) or (H, W, 3), got {image.shape}"
            )
        if self.index < 0:
            raise ValueError(f"Frame index must be >= 0, got {self.index}")

    @property
    def size(self) -> tuple[int, int]:
        """``(height, width)`` in pixels."""
        return int(self.image.shape[0]), int(self.image.shape[1])

    @classmethod
    def empty(cls, height: int = 1, width: int = 1, *, index: int = 0) -> Frame:
        """A black grey frame of the given size."""
        return cls(index=index, image=np.zeros((height, width), dtype=np.uint8))


@dataclass(frozen=True, slots=True)
class Motion:
    """Camera motion from recent frames into the current one.

    Attributes
    ----------
    homographies : ndarray, shape (K, 3, 3), dtype float64
        ``homographies[k]`` maps pixel coordinates of the frame ``k + 1`` steps back
        into the current frame (``x_now ~ H @ x_then``). ``K`` may be 0.
    success : ndarray, shape (K,), dtype bool
        Whether the homography was estimated directly and passed the sanity checks;
        ``False`` marks a fallback (chained estimate or identity).
    """

    homographies: FloatArray = field(default_factory=lambda: np.zeros((0, 3, 3)))
    success: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    def __post_init__(self) -> None:
        homographies = np.asarray(self.homographies, dtype=np.float64)
        if homographies.size == 0:
            homographies = np.zeros((0, 3, 3), dtype=np.float64)
        if homographies.ndim != 3 or homographies.shape[1:] != (3, 3):
            raise ValueError(f"Motion: homographies must be (K, 3, 3), got {homographies.shape}")
        success = np.asarray(self.success, dtype=bool).reshape(-1)
        if success.shape[0] != homographies.shape[0]:
            raise ValueError(
                f"Motion: {homographies.shape[0]} homographies but {success.shape[0]} flags"
            )
        homographies.setflags(write=False)
        success.setflags(write=False)
        object.__setattr__(self, "homographies", homographies)
        object.__setattr__(self, "success", success)

    def __len__(self) -> int:
        return int(self.homographies.shape[0])

    def to_current(self, lag: int) -> FloatArray:
        """Homography from the frame ``lag`` steps back into the current frame.

        Frames beyond what was estimated are taken as not moved (identity).
        """
        if lag < 1:
            raise ValueError(f"lag must be >= 1, got {lag}")
        if lag <= len(self):
            homography: FloatArray = self.homographies[lag - 1]
            return homography
        return np.eye(3)

    @property
    def previous_to_current(self) -> FloatArray:
        """The homography from the previous frame into this one."""
        return self.to_current(1)

    @classmethod
    def empty(cls) -> Motion:
        """No motion estimated: every earlier frame maps by identity."""
        return cls()

    @classmethod
    def identity(cls, count: int) -> Motion:
        """``count`` identity homographies, flagged as successful."""
        return cls(np.repeat(np.eye(3)[None], count, axis=0), np.ones(count, dtype=bool))


@dataclass(frozen=True, slots=True)
class Foreground:
    """The output of a background model for one frame.

    Attributes
    ----------
    mask : ndarray, shape (H, W), dtype bool
        ``True`` where the model sees a moving foreground pixel.
    valid : ndarray, shape (H, W), dtype bool
        ``True`` where the model had the data to decide (inside every warped history
        frame, after warm-up). ``mask`` is ``False`` wherever ``valid`` is.
    """

    mask: BoolArray
    valid: BoolArray

    def __post_init__(self) -> None:
        mask = np.asarray(self.mask)
        valid = np.asarray(self.valid)
        if mask.ndim != 2:
            raise ValueError(f"Foreground: mask must be (H, W), got {mask.shape}")
        if valid.shape != mask.shape:
            raise ValueError(f"Foreground: valid {valid.shape} differs from mask {mask.shape}")
        object.__setattr__(self, "mask", mask.astype(bool, copy=False))
        object.__setattr__(self, "valid", valid.astype(bool, copy=False))

    @property
    def ready(self) -> bool:
        """Whether the model produced any decision (``False`` during warm-up)."""
        return bool(self.valid.any())

    @classmethod
    def empty(cls, height: int, width: int) -> Foreground:
        """No decision anywhere (the model is still warming up)."""
        nothing = np.zeros((height, width), dtype=bool)
        return cls(nothing, nothing)

    @classmethod
    def from_mask(cls, mask: npt.ArrayLike) -> Foreground:
        """A mask decided everywhere."""
        array = np.asarray(mask, dtype=bool)
        return cls(array, np.ones_like(array))


@dataclass(frozen=True, slots=True)
class Detections:
    """Boxes found in one frame.

    Attributes
    ----------
    xyxy : ndarray, shape (N, 4), dtype float64
        ``(x1, y1, x2, y2)`` per box, see the module docstring for the convention.
    scores : ndarray, shape (N,), dtype float64, or None
        An optional confidence per box (higher is more confident).
    """

    xyxy: FloatArray
    scores: FloatArray | None = None

    def __post_init__(self) -> None:
        xyxy = _as_boxes(self.xyxy, "Detections")
        object.__setattr__(self, "xyxy", xyxy)
        if self.scores is not None:
            scores = np.asarray(self.scores, dtype=np.float64).reshape(-1)
            if scores.shape[0] != xyxy.shape[0]:
                raise ValueError(f"Detections: {xyxy.shape[0]} boxes but {scores.shape[0]} scores")
            scores.setflags(write=False)
            object.__setattr__(self, "scores", scores)

    def __len__(self) -> int:
        return int(self.xyxy.shape[0])

    def __getitem__(self, index: Any) -> Detections:
        if isinstance(index, int | np.integer):
            index = [int(index)]
        scores = None if self.scores is None else self.scores[index]
        return Detections(self.xyxy[index], scores)

    @property
    def wh(self) -> FloatArray:
        """Width and height of each box, shape (N, 2)."""
        return self.xyxy[:, 2:] - self.xyxy[:, :2]

    @classmethod
    def empty(cls) -> Detections:
        """No boxes."""
        return cls(np.zeros((0, 4)))


@dataclass(frozen=True, slots=True)
class Tracks:
    """Tracked boxes in one frame.

    Attributes
    ----------
    xyxy : ndarray, shape (N, 4), dtype float64
        One box per live, reported track.
    ids : ndarray, shape (N,), dtype int64
        Track identities, unique within the frame, stable across frames.
    """

    xyxy: FloatArray
    ids: IntArray

    def __post_init__(self) -> None:
        xyxy = _as_boxes(self.xyxy, "Tracks")
        given = np.asarray(self.ids).reshape(-1)
        if given.dtype.kind not in "iub" and given.size:
            if given.dtype.kind != "f" or not np.all(given == np.round(given)):
                # cast to int64, 1.5 and 1.7 would become one track without a word
                raise ValueError(f"Tracks: ids must be whole numbers, got {given[:3]}")
        ids = given.astype(np.int64, copy=False)
        if ids.shape[0] != xyxy.shape[0]:
            raise ValueError(f"Tracks: {xyxy.shape[0]} boxes but {ids.shape[0]} ids")
        if np.unique(ids).shape[0] != ids.shape[0]:
            raise ValueError("Tracks: ids must be unique within a frame")
        ids.setflags(write=False)
        object.__setattr__(self, "xyxy", xyxy)
        object.__setattr__(self, "ids", ids)

    def __len__(self) -> int:
        return int(self.xyxy.shape[0])

    def __getitem__(self, index: Any) -> Tracks:
        if isinstance(index, int | np.integer):
            index = [int(index)]
        return Tracks(self.xyxy[index], self.ids[index])

    def as_detections(self) -> Detections:
        """The boxes without their identities."""
        return Detections(self.xyxy)

    @classmethod
    def empty(cls) -> Tracks:
        """No tracks."""
        return cls(np.zeros((0, 4)), np.zeros(0, dtype=np.int64))
