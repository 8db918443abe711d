"""A method's scale prior: the stage values that are lengths or areas in pixels,
chosen for one object size, and those values for another (``[scale]``).

A dataset declares its objects' typical size (``object_size``, px: the side of a
square of their area), a prior a user knows of a video without its ground truth (the
thesis's size limits, 35 px for VISO and 55 for the baboons, are such knowledge). A
method's ``[scale]`` says which of its values follow it::

    [scale]
    reference = 24            # the object size, px, the values are written for
    lengths = ["denoiser.eps", "denoiser.ko"]   # x object_size / reference
    areas = ["denoiser.m"]                      # x (object_size / reference)^2

A value set explicitly (an override, a tune's explored value) is absolute.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from spot_framework.errors import ConfigError
from spot_framework.stages import STAGE_KINDS


class ScaleSpec(BaseModel):
    """A method's scale prior (``[scale]``): which of its stage values are lengths or
    areas in pixels, and the object size they were chosen for.

    On a sequence whose dataset names its objects' typical size (``object_size``), each
    length is multiplied by ``object_size / reference`` and each area by its square
    (:meth:`Method.at_scale`). A value set explicitly (an override, or a tune's
    explored value) is absolute: it is not scaled.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    reference: float = Field(
        gt=0, allow_inf_nan=False, description="the object size, px, the values are for"
    )
    lengths: list[str] = Field(
        default_factory=list, description="'<kind>.<field>' lengths, px: x size / reference"
    )
    areas: list[str] = Field(
        default_factory=list, description="'<kind>.<field>' areas, px^2: x (size / reference)^2"
    )
    values: dict[str, int | float] = Field(
        default_factory=dict,
        description="the values for objects of `reference` px, where they are not the "
        "stage's own (which then hold where no size is declared)",
    )

    def without(self, keys: Iterable[str]) -> ScaleSpec:
        """The prior less ``keys`` (values now set explicitly) and the fields of any
        kind named ``<kind>.use`` (a swapped stage has other fields)."""
        keys = set(keys)
        swapped = {k.partition(".")[0] for k in keys if k.endswith(".use")}

        def kept(names: list[str]) -> list[str]:
            return [n for n in names if n not in keys and n.partition(".")[0] not in swapped]

        values = {k: v for k, v in self.values.items() if k in kept([k])}
        return self.model_copy(
            update={"lengths": kept(self.lengths), "areas": kept(self.areas), "values": values}
        )


def scaled_values(method: Any, object_size: float | None) -> dict[str, Any]:
    """``method``'s ``[scale]`` values for objects of ``object_size`` px, as overrides
    (``{}`` without a size or a ``[scale]``): lengths x ``object_size / reference``,
    areas x its square, from the ``[scale]``'s own ``values`` where it has them (else
    the stage's). A whole-number field is rounded half up (an odd length, such
    as a kernel side, to the nearest odd number) and each is kept within its field's
    bounds."""
    scale: ScaleSpec | None = method.spec.scale
    if scale is None or object_size is None:
        return {}
    factor = object_size / scale.reference
    values: dict[str, Any] = {}
    for keys, power in ((scale.lengths, 1), (scale.areas, 2)):
        for key in keys:
            kind, _, name = key.partition(".")
            config = method.stage(kind).config
            own = getattr(config, name)
            value = scale.values.get(key, own)
            if isinstance(own, int) and value is not None:  # a whole number stays one
                value = int(value)
            if value is not None:
                field = type(config).model_fields[name]
                odd = power == 1 and isinstance(value, int) and value % 2 == 1
                values[key] = _scaled(value, factor**power, field, odd=odd)
    return values


def _scaled(value: float, factor: float, field: Any, *, odd: bool = False) -> float:
    """``value`` x ``factor`` within ``field``'s bounds; a whole number rounded half
    up (to the nearest odd one if ``odd``)."""
    import annotated_types

    low, high = -math.inf, math.inf
    strict_low = strict_high = False
    for bound in field.metadata:
        if isinstance(bound, annotated_types.Ge):
            low = float(bound.ge)  # type: ignore[arg-type]
        elif isinstance(bound, annotated_types.Gt):
            low, strict_low = float(bound.gt), True  # type: ignore[arg-type]
        elif isinstance(bound, annotated_types.Le):
            high = float(bound.le)  # type: ignore[arg-type]
        elif isinstance(bound, annotated_types.Lt):
            high, strict_high = float(bound.lt), True  # type: ignore[arg-type]
    scaled = value * factor
    if isinstance(value, int):
        whole = 2 * math.floor((scaled - 1) / 2 + 0.5) + 1 if odd else math.floor(scaled + 0.5)
        step = 2 if odd else 1
        while whole < low or (strict_low and whole <= low):
            whole += step
        while whole > high or (strict_high and whole >= high):
            whole -= step
        return int(whole)
    if strict_low:
        low = math.nextafter(low, math.inf)
    if strict_high:
        high = math.nextafter(high, -math.inf)
    return float(min(max(scaled, low), high))


def check_scale_values(method: Any, scale: ScaleSpec, where: str = "") -> None:
    """Each of the ``[scale]``'s ``values`` names one of its lengths or areas and is a
    valid value of its field (for objects of ``reference`` px)."""
    for key, value in scale.values.items():
        named = f"{where}method {method.name!r}, [scale] values {key!r}"
        if key not in (*scale.lengths, *scale.areas):
            raise ConfigError(f"{named}: not one of the [scale]'s lengths or areas")
        kind, _, name = key.partition(".")
        config = method.stage(kind).config
        if isinstance(getattr(config, name), int) and float(value) != int(value):
            raise ConfigError(f"{named}: {name} is a whole number, not {value!r}")
        try:
            type(config).model_validate({**config.model_dump(), name: value})
        except ValidationError as error:
            reason = error.errors()[0]["msg"]
            raise ConfigError(f"{named}: {value!r} is not a valid {name}: {reason}") from None


def check_scale_entry(method: Any, key: str, where: str = "") -> None:
    """A ``[scale]`` entry names a number field of one of ``method``'s stages (a
    :class:`~spot_framework.methods.Method`); ``where``: the file and line, if known."""
    kind_name, _, field_name = key.partition(".")
    kind = kind_name if kind_name in STAGE_KINDS else None
    where = f"{where}method {method.name!r}, [scale] {key!r}"
    if kind is None or not field_name:
        raise ConfigError(f"{where}: entries are '<kind>.<field>'")
    stage = method.stage(kind)
    if field_name not in type(stage.config).model_fields:
        raise ConfigError(f"{where}: {stage.entry.name!r} has no field {field_name!r}")
    value = getattr(stage.config, field_name)
    if value is not None and (isinstance(value, bool) or not isinstance(value, int | float)):
        raise ConfigError(f"{where}: only numbers scale, and {field_name} is {value!r}")
