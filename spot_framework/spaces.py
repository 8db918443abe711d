"""Design spaces: the values of one tunable parameter (:class:`ParamRange`) and every
configuration of a method's ``[space]`` (:class:`SpaceGrid`), made on demand."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, Protocol

from pydantic import BaseModel, ConfigDict, Field, model_validator

from spot_framework.errors import ConfigError

KNOB_LIMIT = 100_000
"""The most values one knob of a space may take (checked before they are listed)."""


class ParamRange(BaseModel):
    """The values one tunable parameter may take: a list, or ``min..max`` by ``step``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    values: list[Any] | None = Field(default=None, description="explicit list of values")
    min: float | None = Field(default=None, description="smallest value (inclusive)")
    max: float | None = Field(default=None, description="largest value (inclusive)")
    step: float | None = Field(default=None, gt=0, description="spacing between values")

    @model_validator(mode="after")
    def _one_form(self) -> ParamRange:
        ranged = (self.min, self.max, self.step)
        if self.values is not None:
            if any(v is not None for v in ranged):
                raise ValueError("give either 'values' or 'min', 'max' and 'step', not both")
            if not self.values:
                raise ValueError("'values' must not be empty")
        elif any(v is None for v in ranged):
            raise ValueError("give 'values', or all of 'min', 'max' and 'step'")
        elif not all(math.isfinite(v) for v in ranged):  # type: ignore[arg-type]
            raise ValueError("min, max and step must be finite numbers")
        elif self.max < self.min:  # type: ignore[operator]
            raise ValueError(f"max ({self.max}) is below min ({self.min})")
        else:
            count = (self.max - self.min) / self.step  # type: ignore[operator]
            if count + 1 > KNOB_LIMIT:
                raise ValueError(
                    f"{count + 1:,.0f} values from {self.min} to {self.max} by {self.step}: more "
                    f"than the {KNOB_LIMIT:,} a knob may have; coarsen its step"
                )
        return self

    def grid(self) -> list[Any]:
        """Every value of the range, in increasing order for ``min..max``."""
        if self.values is not None:
            return list(self.values)
        assert self.min is not None and self.max is not None and self.step is not None
        count = int(math.floor((self.max - self.min) / self.step + 1e-9)) + 1
        values = [self.min + i * self.step for i in range(count)]
        if all(float(v).is_integer() for v in (self.min, self.step)):
            return [int(round(v)) for v in values]
        return [round(v, 10) for v in values]


SPACE_LIMIT = 5_000_000
"""The most configurations a ``[space]`` may have (a tune keeps a feature row for each)."""


class _WithSpace(Protocol):
    @property
    def space(self) -> Mapping[str, ParamRange]: ...


class SpacedMethod(Protocol):
    """What the functions here read of a method: its name and its spec's ``[space]``
    (a resolved :class:`spot_framework.methods.Method` is one)."""

    @property
    def name(self) -> str: ...

    @property
    def spec(self) -> _WithSpace: ...


def space_size(method: SpacedMethod) -> int:
    """The number of configurations of a method's ``[space]``, without listing them."""
    return math.prod(len(method.spec.space[k].grid()) for k in method.spec.space)


class SpaceGrid(Sequence[dict[str, Any]]):
    """Every configuration of a ``[space]`` as override dicts, row-major (the last knob
    varies fastest, as ``itertools.product``), made on demand from its index: a space of
    a million configurations is not a million dicts in memory."""

    def __init__(self, keys: Sequence[str], grids: Sequence[Sequence[Any]]) -> None:
        self.keys = list(keys)
        self.grids = [list(grid) for grid in grids]
        self.shape = tuple(len(grid) for grid in self.grids)

    def __len__(self) -> int:
        return math.prod(self.shape)

    def _at(self, index: int) -> dict[str, Any]:
        config: dict[str, Any] = {}
        for key, grid, size in zip(
            reversed(self.keys), reversed(self.grids), reversed(self.shape), strict=True
        ):
            index, level = divmod(index, size)
            config[key] = grid[level]
        return {key: config[key] for key in self.keys}

    def __getitem__(self, index: Any) -> Any:
        if isinstance(index, slice):
            return [self._at(i) for i in range(*index.indices(len(self)))]
        position = int(index)
        if position < 0:
            position += len(self)
        if not 0 <= position < len(self):
            raise IndexError(f"configuration {index} of a space of {len(self)}")
        return self._at(position)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, SpaceGrid):
            return self.keys == other.keys and self.grids == other.grids
        if isinstance(other, Sequence):
            return len(self) == len(other) and list(self) == list(other)
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def levels(self) -> list[Any]:
        """Per knob, the index of each configuration's value in that knob's grid (one
        integer array of ``len(self)`` per knob)."""
        import numpy as np

        return list(np.unravel_index(np.arange(len(self)), self.shape))


def space_grid(method: SpacedMethod) -> SpaceGrid:
    """Every configuration of a method's ``[space]`` as override dicts (row-major), a
    sequence made on demand.

    A space of more than :data:`SPACE_LIMIT` configurations is refused with a usage
    error: coarsen its steps.
    """
    size = space_size(method)
    if size > SPACE_LIMIT:
        raise ConfigError(
            f"method {method.name!r}: its [space] has {size:,} configurations, more than "
            f"the {SPACE_LIMIT:,} a tune can list; coarsen its steps"
        )
    keys = list(method.spec.space)
    return SpaceGrid(keys, [method.spec.space[k].grid() for k in keys])
