"""A resolved method: each stage looked up and its config validated (phase 2), the
checks across stages, and a method loaded by name, path or ``name:overrides``
(see :mod:`spot_framework.methods`)."""

from __future__ import annotations

import functools
import hashlib
import json
import math
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from spot_framework.errors import ConfigError, UnknownNameError
from spot_framework.methods.spec import (
    MethodSpec,
    Source,
    StageSpec,
    parse_overrides,
    read_method_file,
)
from spot_framework.pipeline import FrameResult, Observer, Pipeline
from spot_framework.registry import Catalogue, MethodEntry, StageEntry, get_catalogue
from spot_framework.scale import check_scale_entry, check_scale_values, scaled_values
from spot_framework.spaces import ParamRange
from spot_framework.specs import split_method
from spot_framework.stages import STAGE_KINDS, StageConfig, StageKind
from spot_framework.types import Frame, ImageArray


@dataclass(frozen=True)
class ResolvedStage:
    """One stage of a resolved method: its class entry and its validated config."""

    kind: StageKind
    entry: StageEntry
    config: StageConfig

    def build(self) -> Any:
        """A fresh instance of the stage."""
        return self.entry.cls(self.config)


@dataclass(frozen=True)
class Method:
    """A method whose stages exist and whose configs are valid (phase 2 passed)."""

    spec: MethodSpec
    stages: tuple[ResolvedStage, ...]

    @property
    def name(self) -> str:
        return self.spec.name

    def stage(self, kind: StageKind) -> ResolvedStage:
        """The resolved stage of ``kind``."""
        for stage in self.stages:
            if stage.kind == kind:
                return stage
        raise KeyError(kind)

    def resolved_spec(self) -> MethodSpec:
        """The spec with every config field spelled out, defaults included."""
        stages = {
            s.kind: StageSpec(use=s.entry.name, config=s.config.model_dump(mode="json"))
            for s in self.stages
        }
        return self.spec.model_copy(update={"stages": stages})

    def digest(self) -> str:
        """A stable hash of the fully resolved spec (what the method computes)."""
        resolved = self.resolved_spec().model_dump(mode="json", exclude={"description"})
        text = json.dumps(resolved, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def with_overrides(self, overrides: Mapping[str, Any]) -> Method:
        """The method with ``{"<kind>.<field>": value}`` applied, validated again.

        Only what the overrides can change is validated again: the configs of the
        stages they touch and the checks on those stages (their ``[space]`` and
        ``[scale]`` entries, the motion coverage); the other stages are kept as
        resolved. A swapped stage (``<kind>.use``) resolves the whole method anew.
        The result is the one a full :func:`resolve` gives (a test holds it).
        """
        spec = self.spec.with_overrides(overrides)
        touched = {key.partition(".")[0] for key in overrides}
        if any(key.partition(".")[2] == "use" for key in overrides):
            return resolve(spec)
        stages = tuple(
            ResolvedStage(
                stage.kind,
                stage.entry,
                _validate_config(
                    spec.name, stage.kind, stage.entry, spec.stage_spec(stage.kind).config,
                    spec.source,
                ),
            )
            if stage.kind in touched
            else stage
            for stage in self.stages
        )  # fmt: skip
        method = Method(spec, stages)
        _check_method(method, kinds=touched)
        return method

    def with_space(self, name: str) -> Method:
        """The method exploring its named space ``name`` (``[spaces.NAME]``)."""
        return resolve(self.spec.with_space(name))

    def scaled_values(self, object_size: float | None) -> dict[str, Any]:
        """The ``[scale]`` values for objects of ``object_size`` px (``{}`` without a
        size or a ``[scale]``): see :func:`spot_framework.scale.scaled_values`."""
        return scaled_values(self, object_size)

    def at_scale(self, object_size: float | None) -> Method:
        """The method for objects of ``object_size`` px (itself without a size or a
        ``[scale]``): :meth:`scaled_values` applied as overrides, so that scaling
        twice is scaling once."""
        values = self.scaled_values(object_size)
        return self.with_overrides(values) if values else self

    def pipeline(self) -> Pipeline:
        """A fresh :class:`~spot_framework.pipeline.Pipeline` running this method."""
        return Pipeline(self)


def resolve(spec: MethodSpec, *, catalogue: Catalogue | None = None) -> Method:
    """Phase 2: look up each stage and validate its config and the ``[space]``."""
    catalogue = catalogue or get_catalogue()
    source = spec.source
    resolved: list[ResolvedStage] = []
    for kind in STAGE_KINDS:
        stage_spec = spec.stage_spec(kind)
        try:
            entry = catalogue.stage(kind, stage_spec.use)
        except UnknownNameError as error:
            raise ConfigError(
                f"{source.where(kind, 'use')}method {spec.name!r}, {kind}: {error}"
            ) from None
        config = _validate_config(spec.name, kind, entry, stage_spec.config, source)
        resolved.append(ResolvedStage(kind, entry, config))
    method = Method(spec, tuple(resolved))
    _check_method(method)
    return method


def _check_method(method: Method, kinds: Iterable[str] | None = None) -> None:
    """The checks across a method's stages: its ``[space]`` and ``[spaces.*]`` entries,
    its ``[scale]``, the motion coverage. ``kinds``: only the entries of these stages
    (the others passed before and nothing of theirs changed)."""
    spec, source = method.spec, method.spec.source
    chosen = None if kinds is None else set(kinds)

    def wanted(key: str) -> bool:
        return chosen is None or key.partition(".")[0] in chosen

    for key, param in spec.space.items():
        if wanted(key):
            _check_space_entry(method, key, param, source)
    for name, space in spec.spaces.items():
        for key, param in space.items():
            if wanted(key):
                _check_space_entry(method, key, param, source, table=f"spaces.{name}")
    if spec.scale is not None:
        for key in [*spec.scale.lengths, *spec.scale.areas]:
            if wanted(key):
                check_scale_entry(method, key, source.where("scale", None))
        check_scale_values(method, spec.scale, source.where("scale", "values"))
    _check_motion_coverage(method, source)


COVERAGE_COMBINATIONS = 10_000
"""Past this many combinations of a space's background and registration knobs, the
motion-coverage check takes each knob alone (the others at their defaults)."""


def _check_motion_coverage(method: Method, source: Source) -> None:
    """Refuse a method whose background reads registered motion further back than its
    registration estimates, at its defaults or anywhere in its ``[space]`` (frames
    beyond it would be taken as not moved, silently)."""

    background, registration = method.stage("background"), method.stage("registration")
    needed = getattr(background.entry.cls, "motion_lags", None)
    served = getattr(registration.entry.cls, "motion_lags_served", None)
    if needed is None or served is None:
        return
    knobs = {
        key: param.grid()
        for key, param in method.spec.space.items()
        if key.partition(".")[0] in ("background", "registration")
    }
    stages = {"background": background, "registration": registration}

    def config(kind: str, chosen: Mapping[str, Any]) -> StageConfig:
        return stages[kind].config.model_copy(
            update={
                k.partition(".")[2]: v for k, v in chosen.items() if k.partition(".")[0] == kind
            }
        )

    def refuse(chosen: Mapping[str, Any], need: int, have: int) -> None:
        at = f" at [space] {dict(chosen)}" if chosen else ""
        overridden = sorted(k for k in source.overridden if k.partition(".")[0] in stages)
        if chosen:
            where = source.where("space")
        elif overridden:  # the disagreement is the override's, not the file's
            where = f"override {', '.join(overridden)}: "
        else:
            where = source.where("registration")
        raise ConfigError(
            f"{where}method {method.name!r}{at}: background {background.entry.name!r} "
            f"reads the registered motion {need} frames back, but registration "
            f"{registration.entry.name!r} estimates {have}: raise the registration's "
            f"reach (e.g. registration.history={need}) or lower the background's"
        )

    # a method passes or fails on its two stages and their knobs alone: one that
    # passed is not walked again (a tune's or a cell's overrides of other stages)
    signature = (
        background.entry.cls, background.config.model_dump_json(),
        registration.entry.cls, registration.config.model_dump_json(),
        tuple((k, tuple(grid)) for k, grid in knobs.items()),
    )  # fmt: skip
    if signature in _COVERED:
        return
    _walk_coverage(knobs, config, needed, served, refuse)
    if len(_COVERED) > 4096:
        _COVERED.clear()
    _COVERED.add(signature)


_COVERED: set[tuple[Any, ...]] = set()
"""The stages and knobs whose motion coverage was checked and held."""


def _walk_coverage(
    knobs: Mapping[str, list[Any]],
    config: Any,
    needed: Any,
    served: Any,
    refuse: Any,
) -> None:
    import itertools

    need, have = needed(config("background", {})), served(config("registration", {}))
    if need > have:  # the defaults first
        refuse({}, need, have)
    if math.prod(len(grid) for grid in knobs.values()) <= COVERAGE_COMBINATIONS:
        # every configuration of the knobs on these two stages: the need is the
        # background's alone and the reach the registration's alone, so the worst
        # configuration pairs the background's largest need with the smallest reach
        def worst(kind: str, pick: Any) -> tuple[dict[str, Any], int]:
            own = {k: grid for k, grid in knobs.items() if k.partition(".")[0] == kind}
            combos = (
                dict(zip(own, combo, strict=True)) for combo in itertools.product(*own.values())
            )
            measure = needed if kind == "background" else served
            found: tuple[dict[str, Any], int] = pick(
                ((c, measure(config(kind, c))) for c in combos), key=lambda cv: cv[1]
            )
            return found

        (bg, need), (reg, have) = worst("background", max), worst("registration", min)
        if need > have:
            refuse({**bg, **reg}, need, have)
        return
    # too many to walk: each knob over its range, the others at their defaults
    for key, grid in knobs.items():
        for value in grid:
            chosen = {key: value}
            need = needed(config("background", chosen))
            have = served(config("registration", chosen))
            if need > have:
                refuse(chosen, need, have)


def _as_kind(name: str) -> StageKind | None:
    for kind in STAGE_KINDS:
        if kind == name:
            return kind
    return None


def _validate_config(
    method: str, kind: StageKind, entry: StageEntry, config: Mapping[str, Any], source: Source
) -> StageConfig:
    fields = entry.cls.Config.model_fields
    for field_name in config:
        if field_name not in fields:
            import difflib

            close = difflib.get_close_matches(field_name, list(fields), n=1)
            hint = (
                f"; did you mean {close[0]!r}?"
                if close
                else (f"; its fields are: {', '.join(fields) or 'none'}")
            )
            raise ConfigError(
                f"{source.where(kind, field_name)}method {method!r}, {kind} stage "
                f"{entry.name!r}: unknown field {field_name!r}{hint}"
            )
    try:
        validated: StageConfig = entry.cls.Config.model_validate(dict(config))
    except ValidationError as error:
        item = error.errors()[0]
        bad_field = str(item["loc"][0]) if item["loc"] else None
        shown = f" (got {config[bad_field]!r})" if bad_field and bad_field in config else ""
        raise ConfigError(
            f"{source.where(kind, bad_field)}method {method!r}, {kind} stage {entry.name!r}, "
            f"field {bad_field!r}: {item['msg']}{shown}"
        ) from None
    return validated


def _check_space_entry(
    method: Method, key: str, param: ParamRange, source: Source, table: str = "space"
) -> None:
    kind_name, _, field_name = key.partition(".")
    where = source.where(table, key)
    kind = _as_kind(kind_name)
    if kind is None or not field_name:
        raise ConfigError(
            f"{where}method {method.name!r}, [{table}] {key!r}: keys are '<kind>.<field>'"
        )
    stage = method.stage(kind)
    fields = stage.entry.cls.Config.model_fields
    if field_name not in fields:
        raise ConfigError(
            f"{where}method {method.name!r}, [{table}] {key!r}: {stage.entry.name!r} has no field "
            f"{field_name!r}; its fields are: {', '.join(fields)}"
        )
    base = stage.config.model_dump()
    for value in param.grid():
        try:
            with warnings.catch_warnings():  # a value's warning is for when it is used
                warnings.simplefilter("ignore")
                stage.entry.cls.Config.model_validate({**base, field_name: value})
        except ValidationError as error:
            raise ConfigError(
                f"{where}method {method.name!r}, [{table}] {key!r}: value {value!r} is outside the "
                f"field's valid values: {error.errors()[0]['msg']}"
            ) from None


def method_spec(entry: MethodEntry) -> MethodSpec:
    """The spec of a registered method: as given, or read from its file (once)."""
    if entry.spec is not None:
        return entry.spec
    assert entry.source is not None  # a file-registered method has its path
    return _read_cached(entry.source)


@functools.lru_cache(maxsize=256)
def _read_cached(path: Path) -> MethodSpec:
    spec = read_method_file(path)
    return spec


def load_method(
    name_or_path: str | Path,
    overrides: Mapping[str, Any] | Iterable[str] | None = None,
    *,
    catalogue: Catalogue | None = None,
) -> Method:
    """Resolve a method by registered name, ``.toml`` path, or ``name:overrides``.

    Parameters
    ----------
    name_or_path
        ``"spot"``, ``"path/to/method.toml"``, or ``"spot:background.s=48,..."``.
    overrides
        ``{"background.s": 48}`` or ``["background.s=48"]``, applied after any in the
        name.

    Examples
    --------
    >>> method = load_method("fd", {"background.threshold": 30})  # doctest: +SKIP
    """
    catalogue = catalogue or get_catalogue()
    text = str(name_or_path)
    inline: dict[str, Any] = {}
    base = text
    if not text.endswith(".toml") and ":" in text and not _is_path(text, exists=True):
        base, assignments = split_method(text)
        inline = parse_overrides(assignments)
    if base.endswith(".toml") or _is_path(base):
        spec = read_method_file(base)
    else:
        spec = method_spec(catalogue.method(base))
    if overrides:
        if isinstance(overrides, Mapping):
            inline.update(overrides)
        else:
            for item in overrides:
                inline.update(parse_overrides(item))
    if inline:
        _check_override_fields(spec, inline, catalogue)
        spec = spec.with_overrides(inline)
    return resolve(spec, catalogue=catalogue)


def _is_path(text: str, *, exists: bool = False) -> bool:
    """Whether ``text`` names a file (or, with ``exists``, anything) on disk; a string
    no file system could hold (too long, a NUL) names nothing."""
    try:
        path = Path(text)
        return path.exists() if exists else path.is_file()
    except (OSError, ValueError):
        return False


def _check_override_fields(
    spec: MethodSpec, overrides: Mapping[str, Any], catalogue: Catalogue
) -> None:
    """An override naming a field the stage does not have is an error, with a hint."""
    import difflib

    for key in overrides:
        kind_name, _, field_name = key.partition(".")
        kind = _as_kind(kind_name)
        if kind is None:
            raise ConfigError(
                f"method {spec.name!r}: override {key!r}: unknown stage kind {kind_name!r}; "
                f"kinds are {', '.join(STAGE_KINDS)}"
            )
        if field_name == "use":
            continue
        use = overrides.get(f"{kind}.use", spec.stage_spec(kind).use)
        entry = catalogue.stage(kind, str(use))
        fields = list(entry.cls.Config.model_fields)
        if field_name not in fields:
            close = difflib.get_close_matches(field_name, fields, n=1)
            hint = (
                f"; did you mean {close[0]!r}?"
                if close
                else (f"; its fields are: {', '.join(fields) or 'none'}")
            )
            raise ConfigError(
                f"method {spec.name!r}: override {key!r}: {kind} stage {entry.name!r} has no "
                f"field {field_name!r}{hint}"
            )


def run_method(
    method: Method | str,
    frames: Iterable[Frame | ImageArray],
    *,
    observers: Sequence[Observer] = (),
    fps: float = 10.0,
) -> Iterator[FrameResult]:
    """Run a method (or a method name) over any iterable of frames, lazily."""
    if isinstance(method, str):
        method = load_method(method)
    return Pipeline(method).run(frames, observers=observers, fps=fps)
