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

A stage may also declare *steps* (:class:`Step`), so that the shared-work grid
(``spot-bench tune``) reuses each step's output across every configuration that agrees
on the fields it depends on; see :func:`stage_steps`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, Protocol, get_args, runtime_checkable

from pydantic import BaseModel, ConfigDict, ValidationInfo, field_validator

from spot_framework.types import BoolArray, Detections, Foreground, ImageArray, Motion, Tracks

StageKind = Literal[
    "preprocessor", "registration", "background", "denoiser", "regions", "associator"
]
STAGE_KINDS: tuple[StageKind, ...] = get_args(StageKind)


class StageConfig(BaseModel):
    """Base of every stage's ``Config``: unknown fields are errors, values are frozen,
    and a number field refuses ``true``/``false`` (pydantic would read them as 1 and 0:
    ``fd:background.threshold=true`` is a mistake to name, not a threshold of 1)."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)

    @field_validator("*", mode="before")
    @classmethod
    def _no_bool_for_numbers(cls, value: Any, info: ValidationInfo) -> Any:
        if isinstance(value, bool) and info.field_name is not None:
            field = cls.model_fields[info.field_name]
            if field.annotation in (int, float) or _numbers_only(field.annotation):
                raise ValueError(f"{value!r} is not a number")
        return value


def _numbers_only(annotation: Any) -> bool:
    """An ``int | None``-like annotation: numbers (and None), no bool."""
    import types
    import typing

    if typing.get_origin(annotation) not in (typing.Union, types.UnionType):
        return False
    members = set(typing.get_args(annotation)) - {type(None)}
    return bool(members) and members <= {int, float}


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
    """Estimates camera motion from recent frames into the current one.

    A registration may define ``observe_foreground(mask)``: the pipeline calls it
    before registering frame n with the final mask of frame n - 2
    (:data:`spot_framework.pipeline.FOREGROUND_LAG`), the same in serial and
    overlapped runs.
    """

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


@dataclass(frozen=True)
class Step:
    """One step of a stage's per-frame work, and the config fields it reads.

    A stage that declares ``steps: ClassVar[tuple[Step, ...]]`` also defines
    ``step(name, value)``. The first step receives the per-frame method's arguments as
    a tuple (``(mask,)`` for a denoiser, ``(image, motion)`` for a background); each
    later step receives the previous step's output; the last step returns what the
    per-frame method returns. The per-frame method must equal the steps run in order.

    The contract that makes sharing exact: a step's output (and any state it keeps
    across frames) depends only on its input and on ``fields``. Its result may then
    depend on the fields of earlier steps only through that input. A config field no
    step names is taken to be read by the first step.
    """

    name: str
    fields: tuple[str, ...] = ()


def stage_steps(cls: type[Any]) -> tuple[Step, ...]:
    """The steps a stage class declares (empty: the stage is one step), checked.

    Raises
    ------
    TypeError
        If the declaration names a field the stage's config does not have, repeats a
        step or a field, or comes without a ``step`` method.
    """
    steps: Sequence[Step] = getattr(cls, "steps", ())
    if not steps:
        return ()
    where = getattr(cls, "name", cls.__name__)
    fields = set(cls.Config.model_fields)
    names = [s.name for s in steps]
    named = [f for s in steps for f in s.fields]
    if len(set(names)) != len(names):
        raise TypeError(f"{where}: steps repeat a name: {names}")
    if len(set(named)) != len(named):
        raise TypeError(f"{where}: a field belongs to two steps: {named}")
    unknown = sorted(set(named) - fields)
    if unknown:
        raise TypeError(f"{where}: steps name fields its Config lacks: {', '.join(unknown)}")
    if not callable(getattr(cls, "step", None)):
        raise TypeError(f"{where}: declares steps but has no step(name, value) method")
    return tuple(steps)
