"""A method's spec: its TOML file read and checked for shape (phase 1), and
overrides parsed into typed values (see :mod:`spot_framework.methods`)."""

from __future__ import annotations

import json
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError

from spot_framework.errors import ConfigError, UsageError
from spot_framework.scale import ScaleSpec
from spot_framework.spaces import ParamRange
from spot_framework.specs import OVERRIDE_KEY, split_assignment, split_overrides
from spot_framework.stages import STAGE_KINDS, StageKind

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
class Source:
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
    _source: Source | None = PrivateAttr(default=None)

    @property
    def source(self) -> Source:
        return self._source or Source()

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


def parse_method(document: Mapping[str, Any], *, source: Source | None = None) -> MethodSpec:
    """Phase 1: check a method document's shape and build its :class:`MethodSpec`."""
    source = source or Source()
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


def _parse_space(raw: Any, source: Source, table: str) -> dict[str, ParamRange]:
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
    return parse_method(document, source=Source(path, text))


def _first_error(error: ValidationError) -> str:
    parts = []
    for item in error.errors():
        location = ".".join(str(p) for p in item["loc"])
        message = item["msg"]
        parts.append(f"{location}: {message}" if location else message)
    return "; ".join(parts)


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
