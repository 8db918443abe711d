"""Stage contracts: one ``typing.Protocol`` per kind of pipeline stage.

A stage is a class with

- ``name``: ``"<namespace>.<name>"``, e.g. ``"spot.dbscan"``;
- ``kind``: one of :data:`STAGE_KINDS`;
- ``Config``: a nested pydantic model (``extra="forbid"``, every field described and
  range-checked), subclassing :class:`StageConfig`;
- a constructor taking an instance of that config;
- ``reset()``, which forgets all state kept across frames;
- one per-frame method, named after what the kind does.

Stages keep their own state across frames (history, particles); the pipeline calls
them in order, once per frame. Data flow for one frame::

    image --preprocessor--> image --registration--> Motion
    image + Motion --background--> Foreground
    mask --denoiser--> mask --regions--> Detections
    Detections + Motion --associator--> Tracks
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal, Protocol, get_args, runtime_checkable

from pydantic import BaseModel, ConfigDict

from spot_framework.types import BoolArray, Detections, Foreground, ImageArray, Motion, Tracks

StageKind = Literal[
    "preprocessor", "registration", "background", "denoiser", "regions", "associator"
]
STAGE_KINDS: tuple[StageKind, ...] = get_args(StageKind)


class StageConfig(BaseModel):
    """Base of every stage's ``Config``: unknown fields are errors, values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


class EmptyConfig(StageConfig):
    """A stage without parameters."""


@runtime_checkable
class Stage(Protocol):
    """What every stage has, whatever its kind."""

    name: ClassVar[str]
    kind: ClassVar[StageKind]
    Config: ClassVar[type[StageConfig]]
    config: StageConfig

    def reset(self) -> None:
        """Forget every state kept across frames."""


class Preprocessor(Stage, Protocol):
    """Turns a raw frame into the image the later stages work on."""

    def preprocess(self, image: ImageArray) -> ImageArray:
        """Return the preprocessed image: (H, W) or (H, W, C), uint8."""


class Registration(Stage, Protocol):
    """Estimates camera motion from recent frames into the current one."""

    def register(self, image: ImageArray) -> Motion:
        """Return the homographies from recent preprocessed frames into ``image``.

        Failure is reported in :attr:`Motion.success`, never raised.
        """


class Background(Stage, Protocol):
    """A background model: separates moving foreground from the scene.

    A model that warps earlier frames by the registration's homographies says how far
    back it reads them with an optional classmethod ``motion_lags(config) -> int``;
    a registration says how far back it serves them with ``motion_lags_served(config)
    -> int``. When both stages of a method declare theirs, the method loader refuses
    a method (its defaults, or any configuration of its ``[space]``) whose background
    would read a lag its registration does not estimate.
    """

    def apply(self, image: ImageArray, motion: Motion) -> Foreground:
        """Return the foreground of the preprocessed ``image``."""


class Denoiser(Stage, Protocol):
    """Cleans a foreground mask."""

    def denoise(self, mask: BoolArray) -> BoolArray:
        """Return the cleaned (H, W) boolean mask."""


class Regions(Stage, Protocol):
    """Turns a mask into boxes."""

    def extract(self, mask: BoolArray) -> Detections:
        """Return the boxes of the mask's blobs."""


class Associator(Stage, Protocol):
    """Links detections across frames into tracks."""

    def associate(self, detections: Detections, motion: Motion) -> Tracks:
        """Return the tracks reported for this frame."""


PROTOCOLS: dict[StageKind, type[Any]] = {
    "preprocessor": Preprocessor,
    "registration": Registration,
    "background": Background,
    "denoiser": Denoiser,
    "regions": Regions,
    "associator": Associator,
}
"""The protocol of each kind."""

FRAME_METHODS: dict[StageKind, str] = {
    "preprocessor": "preprocess",
    "registration": "register",
    "background": "apply",
    "denoiser": "denoise",
    "regions": "extract",
    "associator": "associate",
}
"""The per-frame method of each kind."""
