"""What plugins register: the catalogue's entries (a stage class, a method's spec or
file, a dataset's factory, a metric) and the registries a plugin's hooks fill
(:mod:`spot_framework.hookspecs`); :mod:`spot_framework.registry` loads the plugins
and gathers their entries into the catalogue."""

from __future__ import annotations

import re
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from spot_framework.errors import DuplicateNameError, PluginError
from spot_framework.stages import FRAME_METHODS, STAGE_KINDS, StageConfig, StageKind

if TYPE_CHECKING:
    from spot_framework.datasets.base import Dataset
    from spot_framework.methods.spec import MethodSpec
    from spot_framework.scoring.family import ScoreFamily
    from spot_framework.scoring.metrics import Metric

_NAME_PATTERN = re.compile(r"^[a-z][a-z0-9_]*\.[a-z][a-z0-9_]*$")
_METHOD_PATTERN = re.compile(r"^[a-z][a-z0-9_+\-]*$")
_DATASET_PATTERN = re.compile(r"^[a-z][a-z0-9_\-]*$")

DatasetFactory = Callable[[str | None, dict[str, str]], "Dataset"]


@dataclass(frozen=True)
class StageEntry:
    """A registered stage class and the plugin it came from."""

    kind: StageKind
    name: str
    cls: type[Any]
    plugin: str

    @property
    def what(self) -> str:
        return f"{self.kind} stage"

    @property
    def label(self) -> str:
        return self.name

    @property
    def description(self) -> str:
        doc = (self.cls.__doc__ or "").strip()
        return doc.splitlines()[0] if doc else ""


@dataclass(frozen=True)
class MethodEntry:
    """A registered method and the plugin it came from.

    A method registered from a file holds the file's path only (``spec`` is None):
    reading and checking it is :mod:`spot_framework.methods`' work, done when the
    method is first used (``methods.method_spec``), so loading plugins needs neither
    the method parser nor the pipeline.
    """

    name: str
    spec: MethodSpec | None
    plugin: str
    source: Path | None = None
    what = "method"

    @property
    def label(self) -> str:
        return self.name


@dataclass(frozen=True)
class DatasetEntry:
    """A registered dataset kind and the plugin it came from."""

    kind: str
    factory: DatasetFactory
    description: str
    plugin: str
    what = "dataset"

    @property
    def label(self) -> str:
        return self.kind


@dataclass(frozen=True)
class MetricEntry:
    """A registered metric, the plugin it came from, and the score family that
    computes it (``None``: computed from the detection counts, ``from_counts``)."""

    metric: Metric
    plugin: str
    family: ScoreFamily | None = None
    what = "metric"

    @property
    def label(self) -> str:
        return self.metric.name


def _check_stage_class(stage: type[Any]) -> tuple[StageKind, str]:
    where = getattr(stage, "__qualname__", repr(stage))
    name = getattr(stage, "name", None)
    kind = getattr(stage, "kind", None)
    if not isinstance(name, str) or not _NAME_PATTERN.match(name):
        raise PluginError(
            f"stage class {where}: name must look like '<namespace>.<name>' "
            f"(lowercase, e.g. 'spot.dbscan'), got {name!r}"
        )
    if kind not in STAGE_KINDS:
        raise PluginError(f"stage {name!r}: kind must be one of {STAGE_KINDS}, got {kind!r}")
    config = getattr(stage, "Config", None)
    if not (isinstance(config, type) and issubclass(config, StageConfig)):
        raise PluginError(f"stage {name!r}: Config must subclass spot_framework.StageConfig")
    if config.model_config.get("extra") != "forbid":
        raise PluginError(f"stage {name!r}: Config must forbid unknown fields")
    for field_name, info in config.model_fields.items():
        if not info.description:
            raise PluginError(f"stage {name!r}: config field {field_name!r} has no description")
    for method in ("reset", FRAME_METHODS[kind]):
        if not callable(getattr(stage, method, None)):
            raise PluginError(f"stage {name!r} ({kind}) has no {method}() method")
    return kind, name


class StageRegistry:
    """Where a plugin registers its stage classes (see ``spot_register_stages``)."""

    def __init__(self, plugin: str) -> None:
        self.plugin = plugin
        self.entries: list[StageEntry] = []

    def add(self, stage: type[Any]) -> None:
        """Register a stage class (its ``name`` and ``kind`` say where it goes)."""
        kind, name = _check_stage_class(stage)
        if any(e.kind == kind and e.name == name for e in self.entries):
            raise DuplicateNameError(f"{kind} stage", name, self.plugin, self.plugin)
        self.entries.append(StageEntry(kind, name, stage, self.plugin))


class MethodRegistry:
    """Where a plugin registers its methods (see ``spot_register_methods``)."""

    def __init__(self, plugin: str) -> None:
        self.plugin = plugin
        self.entries: list[MethodEntry] = []

    def add(self, spec: MethodSpec, *, source: Path | None = None) -> None:
        """Register a method built in Python."""
        self._add(spec.name, spec, source)

    def add_file(self, path: str | Path) -> None:
        """Register a method from its TOML file: its name is read now, the rest when the
        method is first used."""
        path = Path(path)
        try:
            document = tomllib.loads(path.read_text(encoding="utf-8"))
        except OSError as error:
            raise PluginError(f"{path}: cannot read the method file: {error}") from None
        except tomllib.TOMLDecodeError as error:
            raise PluginError(f"{path}: not valid TOML: {error}") from None
        name = document.get("name")
        if not isinstance(name, str):
            raise PluginError(f'{path}: a method file needs name = "..."')
        self._add(name, None, path)

    def _add(self, name: str, spec: MethodSpec | None, source: Path | None) -> None:
        if not _METHOD_PATTERN.match(name):
            raise PluginError(
                f"method name {name!r} must be lowercase letters, digits, '_', '-' or '+'"
            )
        if any(e.name == name for e in self.entries):
            raise DuplicateNameError("method", name, self.plugin, self.plugin)
        self.entries.append(MethodEntry(name, spec, self.plugin, source))


class DatasetRegistry:
    """Where a plugin registers dataset kinds (see ``spot_register_datasets``)."""

    def __init__(self, plugin: str) -> None:
        self.plugin = plugin
        self.entries: list[DatasetEntry] = []

    def add(self, kind: str, factory: DatasetFactory, *, description: str = "") -> None:
        """Register a dataset kind, named in specs as ``KIND[:ARGUMENT][:options]``."""
        if not _DATASET_PATTERN.match(kind):
            raise PluginError(f"dataset kind {kind!r} must be lowercase letters, digits, '-'")
        if any(e.kind == kind for e in self.entries):
            raise DuplicateNameError("dataset", kind, self.plugin, self.plugin)
        self.entries.append(DatasetEntry(kind, factory, description, self.plugin))


class MetricRegistry:
    """Where a plugin registers metrics (see ``spot_register_metrics``)."""

    def __init__(self, plugin: str) -> None:
        self.plugin = plugin
        self.entries: list[MetricEntry] = []

    def add(self, metric: Metric) -> None:
        """Register a metric computed from the detection counts (``from_counts``)."""
        if metric.from_counts is None:
            raise PluginError(
                f"metric {metric.name!r}: a plugin's metric is computed from the detection "
                "counts; give it from_counts (or register a score family: add_family)"
            )
        self._add(metric, None)

    def add_family(self, family: ScoreFamily) -> None:
        """Register a score family (:class:`spot_framework.scoring.families.ScoreFamily`)
        with per-frame state of its own: each of its ``metrics`` joins the metric table,
        computed by the family for every sequence, dataset line and tune sample."""
        from spot_framework.scoring.family import BUILTIN_FAMILY_NAMES, ScoreFamily

        where = f"score family {getattr(family, 'name', family)!r}"
        if not isinstance(family, ScoreFamily):
            raise PluginError(f"{where}: not a ScoreFamily (spot_framework.scoring.families)")
        if family.name in BUILTIN_FAMILY_NAMES or any(
            e.family is not None and e.family.name == family.name for e in self.entries
        ):
            raise PluginError(f"{where}: the name is taken")
        if family.level != "boxes":
            raise PluginError(f"{where}: a plugin's family scores boxes (level 'boxes')")
        if not family.metrics:
            raise PluginError(f"{where}: it has no metrics")
        missing = [m.name for m in family.metrics if m.name not in family.fields()]
        if missing:
            raise PluginError(f"{where}: its fields() lack its metrics {missing}")
        for metric in family.metrics:
            self._add(metric, family)

    def _add(self, metric: Metric, family: ScoreFamily | None) -> None:
        from spot_framework.scoring.metrics import BUILTIN

        if not re.fullmatch(r"[a-z][a-z0-9_]*", metric.name):
            raise PluginError(f"metric name {metric.name!r} must be lowercase snake_case")
        if any(m.name == metric.name for m in BUILTIN):
            raise DuplicateNameError("metric", metric.name, "spot_framework", self.plugin)
        if any(e.metric.name == metric.name for e in self.entries):
            raise DuplicateNameError("metric", metric.name, self.plugin, self.plugin)
        self.entries.append(MetricEntry(metric, self.plugin, family))
