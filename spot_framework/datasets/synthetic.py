"""Small generated scenes with exact ground truth.

``synthetic-squares`` is the simplest scene that still needs a background model: a
smooth, textured background (so that registration has features and frame
differencing sees edges when the camera moves), a few low-contrast squares moving
along straight lines, sensor noise, and optional sub-pixel camera jitter. It is
deterministic from its seed and renders each frame on demand.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from spot_framework.datasets.base import GroundTruth, declared_object_size, object_size_field
from spot_framework.errors import UsageError
from spot_framework.types import Frame


def textured_background(
    height: int, width: int, *, rng: np.random.Generator, scale: float = 6.0
) -> np.ndarray:
    """A smooth random texture in roughly [40, 215], float32, shape (H, W)."""
    noise = rng.normal(0.0, 1.0, size=(height, width)).astype(np.float32)
    smooth = cv2.GaussianBlur(noise, (0, 0), sigmaX=scale)
    fine = cv2.GaussianBlur(noise, (0, 0), sigmaX=1.2)
    texture = smooth / (smooth.std() + 1e-6) * 30.0 + fine / (fine.std() + 1e-6) * 12.0
    background: np.ndarray = np.clip(128.0 + texture, 40.0, 215.0).astype(np.float32)
    return background


class SquaresOptions(BaseModel):
    """Options of ``synthetic-squares``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    frames: int = Field(40, ge=2, le=100_000, description="number of frames")
    size: int = Field(128, ge=32, le=8192, description="frame width and height, px")
    squares: int = Field(3, ge=1, le=1000, description="number of moving squares")
    side: int = Field(6, ge=2, le=100, description="side of each square, px")
    contrast: float = Field(20.0, gt=0, le=200, description="grey-level offset of a square")
    speed: float = Field(2.0, ge=0, le=50, description="px per frame")
    noise: float = Field(2.0, ge=0, le=50, description="sensor noise sigma, grey levels")
    jitter: float = Field(0.0, ge=0, le=20, description="camera jitter sigma, px")
    seed: int = Field(0, ge=0, description="random seed")
    fps: float = Field(10.0, gt=0, description="frames per second")
    object_size: float | None = object_size_field("side")


@dataclass
class SquaresSequence:
    """A rendered ``synthetic-squares`` sequence (see :class:`SquaresOptions`)."""

    options: SquaresOptions
    name: str = "squares"
    max_target_size: float | None = None
    _background: np.ndarray = field(init=False, repr=False)
    _starts: np.ndarray = field(init=False, repr=False)
    _velocities: np.ndarray = field(init=False, repr=False)
    _offsets: np.ndarray = field(init=False, repr=False)

    @property
    def object_size_source(self) -> str | None:
        """Where :attr:`object_size` comes from: ``given``, or the squares' side."""
        given = self.options.object_size
        return ("given" if given else None) if given is not None else "the squares' side"

    @property
    def object_size(self) -> float | None:
        """The squares' side, or the ``object_size`` option (0: none)."""
        return declared_object_size(self.options.object_size, float(self.options.side))

    def __post_init__(self) -> None:
        o = self.options
        rng = np.random.default_rng(o.seed)
        margin = 8
        self._background = textured_background(o.size + 2 * margin, o.size + 2 * margin, rng=rng)
        angles = rng.uniform(0, 2 * np.pi, o.squares)
        self._velocities = o.speed * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        # start so that the whole path stays inside the frame
        travel = self._velocities * (o.frames - 1)
        low = np.maximum(2.0, 2.0 - travel)
        high = np.minimum(o.size - o.side - 2.0, o.size - o.side - 2.0 - travel)
        high = np.maximum(high, low)
        self._starts = rng.uniform(low, high)
        self._offsets = (
            rng.normal(0.0, o.jitter, size=(o.frames, 2)) if o.jitter else np.zeros((o.frames, 2))
        )
        self._margin = margin
        self._noise_seed = int(rng.integers(2**31))

    @property
    def num_frames(self) -> int:
        return self.options.frames

    @property
    def size(self) -> tuple[int, int]:
        return self.options.size, self.options.size

    @property
    def fps(self) -> float:
        return self.options.fps

    def positions(self, index: int) -> np.ndarray:
        """Top-left corners of the squares in frame ``index``, shape (S, 2) (x, y)."""
        corners: np.ndarray = self._starts + self._velocities * index
        return corners

    @property
    def ground_truth(self) -> GroundTruth:
        o = self.options
        frames, ids, boxes = [], [], []
        for index in range(o.frames):
            corner = np.round(self.positions(index))
            for track, (x, y) in enumerate(corner):
                frames.append(index)
                ids.append(track + 1)
                boxes.append((x, y, x + o.side, y + o.side))
        return GroundTruth(np.array(frames), np.array(ids), np.array(boxes), o.frames)

    def camera(self, index: int) -> np.ndarray:
        """The renderer's exact camera at frame ``index``: the 3x3 map from the
        background's pixels into the frame's (the squares are placed in the frame)."""
        dx, dy = self._offsets[index]
        m = self._margin
        return np.array([[1.0, 0.0, -m + dx], [0.0, 1.0, -m + dy], [0.0, 0.0, 1.0]])

    def render(self, index: int) -> np.ndarray:
        """Frame ``index`` as a uint8 grey image."""
        o = self.options
        m = self._margin
        dx, dy = self._offsets[index]
        shift = np.array([[1, 0, -m + dx], [0, 1, -m + dy]], dtype=np.float32)
        image: np.ndarray = cv2.warpAffine(
            self._background,
            shift,
            (o.size, o.size),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REFLECT,
        )
        for x, y in np.round(self.positions(index)).astype(int):
            # targets are placed in image coordinates: the ground truth is exact
            image[y : y + o.side, x : x + o.side] += o.contrast
        rng = np.random.default_rng((self._noise_seed, index))
        if o.noise:
            image = image + rng.normal(0.0, o.noise, size=image.shape).astype(np.float32)
        frame: np.ndarray = np.clip(np.round(image), 0, 255).astype(np.uint8)
        return frame

    def frames(self) -> Iterator[Frame]:
        for index in range(self.options.frames):
            yield Frame(index=index, image=self.render(index), timestamp=index / self.fps)


@dataclass
class SquaresDataset:
    """A dataset of one ``synthetic-squares`` sequence."""

    options: SquaresOptions
    name: str = "synthetic-squares"

    def sequences(self) -> Iterator[SquaresSequence]:
        yield SquaresSequence(self.options, name=f"squares-{self.options.seed}")


def parse_options(model: type[BaseModel], kind: str, options: dict[str, str]) -> BaseModel:
    """Validate a dataset spec's options; errors name the dataset and the option."""
    try:
        return model.model_validate(options)
    except ValidationError as error:
        item = error.errors()[0]
        where = ".".join(str(p) for p in item["loc"])
        fields = ", ".join(model.model_fields)
        raise UsageError(
            f"dataset {kind!r}, option {where!r}: {item['msg']} (options: {fields})"
        ) from None


def open_squares(argument: str | None, options: dict[str, str]) -> SquaresDataset:
    """Factory of the ``synthetic-squares`` dataset kind."""
    if argument:
        raise UsageError(
            f"dataset 'synthetic-squares' takes no path (got {argument!r}); "
            "options go as synthetic-squares:frames=60,seed=1"
        )
    parsed = parse_options(SquaresOptions, "synthetic-squares", options)
    assert isinstance(parsed, SquaresOptions)
    return SquaresDataset(parsed)
