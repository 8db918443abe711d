"""Methods as data: a method is a composition of stages, written as a TOML file.

A method file::

    name = "fd"
    description = "Frame differencing with morphology and connected components"

    [preprocessor]
    use = "generic.gray"

    [background]
    use = "baseline.frame_difference"
    threshold = 20          # the rest of the table is the stage's config

    [space]                 # optional: tunable parameters and their ranges
    "background.threshold" = { min = 5, max = 60, step = 5 }
    "denoiser.kernel" = [3, 5, 7]

    [scale]                 # optional: values that follow the objects' size
    reference = 6           # the object size, px, the values above are for
    lengths = ["denoiser.kernel"]  # scaled by object_size / reference on each sequence

Unset kinds use the identity stage (``generic.identity``). A method is validated in
two phases: the file's shape (:func:`read_method_file`), then each stage's ``Config``
and the ``[space]`` against those configs (:func:`resolve`). Errors name the file,
the line where one can be found, the stage and the field.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import re
import tomllib
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError

from spot_framework.errors import ConfigError, UnknownNameError, UsageError
from spot_framework.registry import Catalogue, MethodEntry, StageEntry, get_catalogue
from spot_framework.scale import ScaleSpec, check_scale_entry, check_scale_values, scaled_values

# the design-space API, re-exported where it was first defined
from spot_framework.spaces import SPACE_LIMIT as SPACE_LIMIT
from spot_framework.spaces import ParamRange as ParamRange
from spot_framework.spaces import SpaceGrid as SpaceGrid
from spot_framework.spaces import space_grid as space_grid
from spot_framework.spaces import space_size as space_size
from spot_framework.specs import OVERRIDE_KEY, split_assignment, split_method, split_overrides
from spot_framework.stages import STAGE_KINDS, StageConfig, StageKind

IDENTITY_STAGE = "generic.identity"
"""The stage used for every kind a method leaves unset."""

_TOP_LEVEL = {"name", "description", "space", "spaces", "scale", *STAGE_KINDS}


def _locate(text: str, table: str | None, key: str | None) -> int | None:
    """1-based line of ``key`` inside ``[table]`` (or of the table header), if found."""
    lines = text.splitlines()
    start, end = 0, len(lines)
    if table is not None:
        header = re.compile(rf"^\s*\[\s*{re.escape(table)}\s*\]\s*(#.*)?$")
        found = [i for i, line in enumerate(lines) if header.match(line)]
        if not found:
            return None
        start = found[0]
        following = [i for i in range(start + 1, end) if re.match(r"^\s*\[", lines[i])]
        end = following[0] if following else end
        if key is None:
            return start + 1
    if key is None:
        return None
    pattern = re.compile(rf'^\s*("{re.escape(key)}"|{re.escape(key)})\s*=')
    for i in range(start, end):
        if pattern.match(lines[i]):
            return i + 1
    return None


@dataclass(frozen=True)
class _Source:
    """Where a spec came from, to point errors at a file and line."""

    path: Path | None = None
    text: str = ""
    overridden: frozenset[str] = frozenset()  # "<kind>.<field>" set by an override

    def where(self, table: str | None = None, key: str | None = None) -> str:
        if table is not None and f"{table}.{key}" in self.overridden:
            return f"override {table}.{key}: "  # the value is not the file's
        if self.path is None:
            return ""
        line = _locate(self.text, table, key) if self.text else None
        return f"{self.path}:{line}: " if line else f"{self.path}: "


class StageSpec(BaseModel):
    """One stage of a method: which stage to use and its (partial) config."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    use: str = Field(description="registered stage name, '<namespace>.<name>'")
    config: dict[str, Any] = Field(default_factory=dict, description="the stage's config")


class MethodSpec(BaseModel):
    """A method: a name, a description, one stage per kind, and a design space."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(description="the method's registered name")
    description: str = Field(default="", description="one line saying what it is")
    stages: dict[StageKind, StageSpec] = Field(
        default_factory=dict, description="the stage used for each kind; unset kinds: identity"
    )
    space: dict[str, ParamRange] = Field(
        default_factory=dict, description="tunable parameters, '<kind>.<field>' -> range"
    )
    spaces: dict[str, dict[str, ParamRange]] = Field(
        default_factory=dict,
        description="other design spaces by name (e.g. the thesis's grid): tune --space NAME",
    )
    scale: ScaleSpec | None = Field(
        default=None, description="the values that follow the objects' size (``[scale]``)"
    )
    # Where the spec was read from, so that later errors can point at a file and line.
    _source: _Source | None = PrivateAttr(default=None)

    @property
    def source(self) -> _Source:
        return self._source or _Source()

    def stage_spec(self, kind: StageKind) -> StageSpec:
        """The stage of ``kind``, identity when the method leaves it unset."""
        return self.stages.get(kind, StageSpec(use=IDENTITY_STAGE))

    def with_overrides(self, overrides: Mapping[str, Any]) -> MethodSpec:
        """A copy with ``{"<kind>.<field>": value}`` (or ``"<kind>.use"``) applied."""
        stages = {k: (v.use, dict(v.config)) for k, v in self.stages.items()}
        for key, value in overrides.items():
            kind, _, field_name = key.partition(".")
            if kind not in STAGE_KINDS or not field_name:
                raise ConfigError(
                    f"method {self.name!r}: override {key!r} must be '<kind>.<field>' with a kind "
                    f"among {', '.join(STAGE_KINDS)}"
                )
            use, config = stages.get(kind, (IDENTITY_STAGE, {}))
            if field_name == "use":
                stages[kind] = (str(value), {})
            else:
                config[field_name] = value
                stages[kind] = (use, config)
        # a swapped stage has other fields: its kind's [space] entries no longer apply
        swapped = {k for k, (use, _) in stages.items() if use != self.stage_spec(k).use}
        space = {k: v for k, v in self.space.items() if k.partition(".")[0] not in swapped}
        copy = self.model_copy(
            update={
                "stages": {
                    k: StageSpec(use=use, config=config) for k, (use, config) in stages.items()
                },
                "space": space,
                "scale": self.scale.without(overrides) if self.scale is not None else None,
            }
        )
        # errors in an overridden value point at the override, not at the file's line
        source = self.source
        copy._source = replace(source, overridden=source.overridden | frozenset(overrides))
        return copy

    def to_toml(self) -> str:
        """The method as a TOML file that :func:`read_method_file` reads back."""
        lines = [f"name = {_toml_value(self.name)}"]
        if self.description:
            lines.append(f"description = {_toml_value(self.description)}")
        for kind in STAGE_KINDS:
            if kind not in self.stages:
                continue
            stage = self.stages[kind]
            lines += ["", f"[{kind}]", f"use = {_toml_value(stage.use)}"]
            # TOML has no null: a None value is left out (such fields default to None)
            lines += [f"{k} = {_toml_value(v)}" for k, v in stage.config.items() if v is not None]
        if self.scale is not None:
            lines += ["", "[scale]", f"reference = {_toml_value(self.scale.reference)}"]
            lines += [f"lengths = {_toml_value(self.scale.lengths)}"] if self.scale.lengths else []
            lines += [f"areas = {_toml_value(self.scale.areas)}"] if self.scale.areas else []
            if self.scale.values:
                pairs = ", ".join(f"{json.dumps(k)} = {v!r}" for k, v in self.scale.values.items())
                lines.append(f"values = {{ {pairs} }}")
        tables = [("space", self.space)] if self.space else []
        tables += [(f"spaces.{name}", space) for name, space in self.spaces.items()]
        for table, space in tables:
            lines += ["", f"[{table}]"]
            for key, param in space.items():
                body = param.model_dump(exclude_none=True)
                inner = ", ".join(f"{k} = {_toml_value(v)}" for k, v in body.items())
                lines.append(f'"{key}" = {{ {inner} }}')
        return "\n".join(lines) + "\n"

    def with_space(self, name: str) -> MethodSpec:
        """The method with its named space ``name`` as its ``[space]``."""
        if name not in self.spaces:
            known = ", ".join(sorted(self.spaces)) or "none"
            raise UsageError(f"method {self.name!r} has no space {name!r} (its spaces: {known})")
        copy = self.model_copy(update={"space": dict(self.spaces[name])})
        copy._source = self._source
        return copy


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def parse_method(document: Mapping[str, Any], *, source: _Source | None = None) -> MethodSpec:
    """Phase 1: check a method document's shape and build its :class:`MethodSpec`."""
    source = source or _Source()
    unknown = sorted(set(document) - _TOP_LEVEL)
    if unknown:
        raise ConfigError(
            f"{source.where(None, unknown[0])}unknown top-level key {unknown[0]!r}; "
            f"expected name, description, space, spaces, or a stage kind "
            f"({', '.join(STAGE_KINDS)})"
        )
    if "name" not in document:
        raise ConfigError(f"{source.where()}a method needs a 'name'")
    stages: dict[StageKind, StageSpec] = {}
    for kind in STAGE_KINDS:
        if kind not in document:
            continue
        table = document[kind]
        if not isinstance(table, Mapping):
            raise ConfigError(f"{source.where(None, kind)}[{kind}] must be a table")
        if not isinstance(table.get("use"), str):
            raise ConfigError(f'{source.where(kind, None)}[{kind}] needs use = "<stage name>"')
        config = {k: v for k, v in table.items() if k != "use"}
        stages[kind] = StageSpec(use=table["use"], config=config)
    space = _parse_space(document.get("space", {}), source, "space")
    raw_spaces = document.get("spaces", {})
    if not isinstance(raw_spaces, Mapping):
        raise ConfigError(f"{source.where(None, 'spaces')}[spaces] must be a table of spaces")
    spaces = {
        str(name): _parse_space(table, source, f"spaces.{name}")
        for name, table in raw_spaces.items()
    }
    scale = None
    if "scale" in document:
        try:
            scale = ScaleSpec.model_validate(document["scale"])
        except ValidationError as error:
            item = error.errors()[0]
            key = str(item["loc"][0]) if item["loc"] else None
            raise ConfigError(
                f"{source.where('scale', key)}[scale]{f' {key}' if key else ''}: {item['msg']}"
            ) from None
    try:
        spec = MethodSpec(
            name=document["name"],
            description=document.get("description", ""),
            stages=stages,
            space=space,
            spaces=spaces,
            scale=scale,
        )
    except ValidationError as error:
        raise ConfigError(f"{source.where()}{_first_error(error)}") from None
    spec._source = source
    return spec


def _parse_space(raw: Any, source: _Source, table: str) -> dict[str, ParamRange]:
    """A ``[space]`` (or ``[spaces.NAME]``) table: '<kind>.<field>' -> its range."""
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{source.where(None, table)}[{table}] must be a table")
    space: dict[str, ParamRange] = {}
    for key, value in raw.items():
        try:
            param = (
                ParamRange(values=list(value))
                if isinstance(value, list)
                else (ParamRange.model_validate(value))
            )
        except ValidationError as error:
            raise ConfigError(
                f"{source.where(table, key)}[{table}] {key!r}: {_first_error(error)}"
            ) from None
        space[key] = param
    return space


def read_method_file(path: str | Path) -> MethodSpec:
    """Read and shape-check a method TOML file (phase 1)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such method file") from None
    except OSError as error:
        raise ConfigError(f"{path}: cannot read: {error.strerror}") from None
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML: {error}") from None
    return parse_method(document, source=_Source(path, text))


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


def _first_error(error: ValidationError) -> str:
    parts = []
    for item in error.errors():
        location = ".".join(str(p) for p in item["loc"])
        message = item["msg"]
        parts.append(f"{location}: {message}" if location else message)
    return "; ".join(parts)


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
        """The method with ``{"<kind>.<field>": value}`` applied, validated again."""
        return resolve(self.spec.with_overrides(overrides))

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

    def pipeline(self) -> Any:
        """A fresh :class:`~spot_framework.pipeline.Pipeline` running this method."""
        from spot_framework.pipeline import Pipeline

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
    for key, param in spec.space.items():
        _check_space_entry(method, key, param, source)
    for name, space in spec.spaces.items():
        for key, param in space.items():
            _check_space_entry(method, key, param, source, table=f"spaces.{name}")
    if spec.scale is not None:
        for key in [*spec.scale.lengths, *spec.scale.areas]:
            check_scale_entry(method, key, source.where("scale", None))
        check_scale_values(method, spec.scale, source.where("scale", "values"))
    _check_motion_coverage(method, source)
    return method


COVERAGE_COMBINATIONS = 10_000
"""Past this many combinations of a space's background and registration knobs, the
motion-coverage check takes each knob alone (the others at their defaults)."""


def _check_motion_coverage(method: Method, source: _Source) -> None:
    """Refuse a method whose background reads registered motion further back than its
    registration estimates, at its defaults or anywhere in its ``[space]`` (frames
    beyond it would be taken as not moved, silently)."""
    import itertools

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
    combos: Iterable[dict[str, Any]]
    if math.prod(len(grid) for grid in knobs.values()) <= COVERAGE_COMBINATIONS:
        # the defaults first, then every configuration of the knobs on these two stages
        combos = itertools.chain(
            [{}],
            (dict(zip(knobs, combo, strict=True)) for combo in itertools.product(*knobs.values())),
        )
    else:  # too many to walk: each knob over its range, the others at their defaults
        combos = itertools.chain(
            [{}], ({key: value} for key, grid in knobs.items() for value in grid)
        )
    for chosen in combos:
        configs = {
            stage.kind: stage.config.model_copy(
                update={
                    k.partition(".")[2]: v
                    for k, v in chosen.items()
                    if k.partition(".")[0] == stage.kind
                }
            )
            for stage in (background, registration)
        }
        need = needed(configs["background"])
        have = served(configs["registration"])
        if need > have:
            at = f" at [space] {chosen}" if chosen else ""
            overridden = sorted(k for k in source.overridden if k.partition(".")[0] in configs)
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


def _as_kind(name: str) -> StageKind | None:
    for kind in STAGE_KINDS:
        if kind == name:
            return kind
    return None


def _validate_config(
    method: str, kind: StageKind, entry: StageEntry, config: Mapping[str, Any], source: _Source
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
    method: Method, key: str, param: ParamRange, source: _Source, table: str = "space"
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


def parse_overrides(text: str) -> dict[str, Any]:
    """Parse ``"background.s=48,denoiser.eps=2.5"`` into typed values (TOML syntax)."""
    overrides: dict[str, Any] = {}
    for part in split_overrides(text):
        pair = split_assignment(part)
        if pair is None or not re.fullmatch(OVERRIDE_KEY, pair[0]):
            raise ConfigError(f"override {part!r} must look like '<kind>.<field>=<value>'")
        overrides[pair[0]] = _parse_value(pair[1])
    return overrides


def _parse_value(raw: str) -> Any:
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw  # a bare word: a string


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
