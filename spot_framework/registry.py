"""Plugin loading and the registries that plugins fill.

Plugins come from the entry-point group ``spot_framework.plugins`` (ours included:
there is no back door). Loading is lazy: nothing is imported until a stage, method or
dataset is first asked for. A plugin that fails to import, or whose hooks do not
match the specs, is recorded in :attr:`Catalogue.broken` with its error, and every
other plugin still loads.

Set ``SPOT_FRAMEWORK_DISABLE_PLUGIN_AUTOLOAD=1`` to load no entry points (tests that
need a clean manager register plugin objects by hand).
"""

from __future__ import annotations

import importlib.metadata
import os
import re
import threading
import tomllib
import traceback
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pluggy

from spot_framework import hookspecs
from spot_framework.errors import DuplicateNameError, PluginError, UnknownNameError, UsageError
from spot_framework.stages import FRAME_METHODS, STAGE_KINDS, StageConfig, StageKind

if TYPE_CHECKING:
    from spot_framework.datasets.base import Dataset
    from spot_framework.methods import MethodSpec
    from spot_framework.scoring.metrics import Metric, MetricTable

AUTOLOAD_ENV = "SPOT_FRAMEWORK_DISABLE_PLUGIN_AUTOLOAD"
_NAME_PATTERN = re.compile(r"^[a-z][a-z0-9_]*\.[a-z][a-z0-9_]*$")
_METHOD_PATTERN = re.compile(r"^[a-z][a-z0-9_+\-]*$")
_DATASET_PATTERN = re.compile(r"^[a-z][a-z0-9_\-]*$")

DatasetFactory = Callable[[str | None, dict[str, str]], "Dataset"]


BGSLIBRARY_METHODS = frozenset(
    {
        "asbl", "bgs-sigma-delta", "bgs-vibe", "lobster", "lobster+reg", "pawcs",
        "pawcs+reg", "pbas", "pbas+reg", "subsense", "subsense+reg", "two-points",
    }
)  # fmt: skip
"""The methods of the optional BGSLibrary plugin (``plugins/bgslibrary``), named when
one is asked for without it (a test holds this to the plugin's own method files)."""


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
    """A registered metric and the plugin it came from."""

    metric: Metric
    plugin: str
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
        from spot_framework.scoring.metrics import BUILTIN

        if metric.from_counts is None:
            raise PluginError(
                f"metric {metric.name!r}: a plugin's metric is computed from the detection "
                "counts; give it from_counts"
            )
        if not re.fullmatch(r"[a-z][a-z0-9_]*", metric.name):
            raise PluginError(f"metric name {metric.name!r} must be lowercase snake_case")
        if any(m.name == metric.name for m in BUILTIN):
            raise DuplicateNameError("metric", metric.name, "spot_framework", self.plugin)
        if any(e.metric.name == metric.name for e in self.entries):
            raise DuplicateNameError("metric", metric.name, self.plugin, self.plugin)
        self.entries.append(MetricEntry(metric, self.plugin))


@dataclass
class PluginInfo:
    """One loaded plugin: its name, where it came from, and the hooks it implements."""

    name: str
    source: str
    hooks: list[str] = field(default_factory=list)


@dataclass
class Catalogue:
    """Everything the loaded plugins registered."""

    stages: dict[tuple[StageKind, str], StageEntry] = field(default_factory=dict)
    methods: dict[str, MethodEntry] = field(default_factory=dict)
    datasets: dict[str, DatasetEntry] = field(default_factory=dict)
    metric_entries: dict[str, MetricEntry] = field(default_factory=dict)
    plugins: dict[str, PluginInfo] = field(default_factory=dict)
    broken: dict[str, str] = field(default_factory=dict)

    @property
    def metrics(self) -> MetricTable:
        """The metric table: the built-in metrics, then the plugins'."""
        from spot_framework.scoring.metrics import BUILTIN, MetricTable

        return MetricTable([*BUILTIN, *(e.metric for e in self.metric_entries.values())])

    def stage(self, kind: StageKind, name: str) -> StageEntry:
        """The stage of this kind and name, or an error listing close matches."""
        if kind not in STAGE_KINDS:
            raise UnknownNameError("stage kind", kind, STAGE_KINDS)
        try:
            return self.stages[(kind, name)]
        except KeyError:
            known = [n for (k, n) in self.stages if k == kind]
            raise UnknownNameError(f"{kind} stage", name, known, self.broken) from None

    def method(self, name: str) -> MethodEntry:
        """The method of this name, or an error listing close matches (or saying which
        optional plugin brings it)."""
        try:
            return self.methods[name]
        except KeyError:
            if name in BGSLIBRARY_METHODS and not self.broken:
                raise UsageError(
                    f"method {name!r} comes from the optional BGSLibrary plugin, which is not "
                    "installed: install the system OpenCV, then the plugin "
                    "(`pip install ./plugins/bgslibrary` from the project's checkout; "
                    "plugins/bgslibrary/README.md)"
                ) from None
            raise UnknownNameError("method", name, self.methods, self.broken) from None

    def dataset(self, kind: str) -> DatasetEntry:
        """The dataset kind of this name, or an error listing close matches."""
        try:
            return self.datasets[kind]
        except KeyError:
            raise UnknownNameError("dataset", kind, self.datasets, self.broken) from None

    def stages_of(self, kind: StageKind) -> list[StageEntry]:
        """The stages of one kind, sorted by name."""
        return sorted((e for (k, _), e in self.stages.items() if k == kind), key=lambda e: e.name)


def _call_hook(
    manager: pluggy.PluginManager, hook_name: str, registry_factory: Callable[[str], Any]
) -> Iterator[tuple[str, Any, BaseException | None]]:
    """Call one hook plugin by plugin, each with its own registry."""
    caller = getattr(manager.hook, hook_name)
    for impl in caller.get_hookimpls():  # in registration order
        registry = registry_factory(impl.plugin_name)
        try:
            impl.function(registry=registry)
        except KeyboardInterrupt:
            raise
        except BaseException as error:  # a plugin's bug (or sys.exit) must not stop the others
            yield impl.plugin_name, registry, error
        else:
            yield impl.plugin_name, registry, None


def _describe(error: BaseException) -> str:
    if isinstance(error, PluginError):
        return str(error)
    frames = traceback.extract_tb(error.__traceback__)
    where = f" ({frames[-1].filename}:{frames[-1].lineno})" if frames else ""
    return f"{type(error).__name__}: {error}{where}"


def build_catalogue(
    plugins: Iterable[tuple[str, object]] = (), *, entry_points: bool | None = None
) -> Catalogue:
    """Load plugins and collect what they register.

    Parameters
    ----------
    plugins
        Extra ``(name, plugin_object)`` pairs to register before the entry points.
    entry_points
        Load the ``spot_framework.plugins`` entry points; default: unless the
        environment variable ``SPOT_FRAMEWORK_DISABLE_PLUGIN_AUTOLOAD`` is set.
    """
    if entry_points is None:
        entry_points = not os.environ.get(AUTOLOAD_ENV)
    catalogue = Catalogue()
    manager = pluggy.PluginManager(hookspecs.PROJECT_NAME)
    manager.add_hookspecs(hookspecs)

    def register(name: str, plugin: object, source: str) -> None:
        try:
            manager.register(plugin, name=name)
            manager.check_pending()
        except Exception as error:
            if manager.is_registered(plugin):
                manager.unregister(plugin)
            catalogue.broken[name] = _describe(error)
            return
        hooks = [c.name for c in manager.get_hookcallers(plugin) or []]
        catalogue.plugins[name] = PluginInfo(name, source, sorted(hooks))

    for name, plugin in plugins:
        register(name, plugin, "registered in code")
    if entry_points:
        for point in importlib.metadata.entry_points(group=hookspecs.ENTRY_POINT_GROUP):
            dist = getattr(point, "dist", None)
            source = f"{dist.name} {dist.version}" if dist is not None else point.value
            if point.name in catalogue.plugins or point.name in catalogue.broken:
                continue  # the same distribution seen twice on sys.path
            try:
                module = point.load()
            except KeyboardInterrupt:
                raise
            except BaseException as error:  # sys.exit() at import included
                catalogue.broken[point.name] = f"failed to import {point.value}: " + _describe(
                    error
                )
                continue
            register(point.name, module, source)

    def reject(plugin: str, problem: BaseException) -> None:
        catalogue.broken[plugin] = _describe(problem)
        catalogue.plugins.pop(plugin, None)
        tables: tuple[dict[Any, Any], ...] = (
            catalogue.stages,
            catalogue.methods,
            catalogue.datasets,
            catalogue.metric_entries,
        )
        for table in tables:
            for key in [k for k, entry in table.items() if entry.plugin == plugin]:
                del table[key]

    # stages first, so that every method and dataset sees them all
    hooks: list[tuple[str, Callable[[str], Any], dict[Any, Any], Callable[[Any], Any]]] = [
        ("spot_register_stages", StageRegistry, catalogue.stages, lambda e: (e.kind, e.name)),
        ("spot_register_methods", MethodRegistry, catalogue.methods, lambda e: e.name),
        ("spot_register_datasets", DatasetRegistry, catalogue.datasets, lambda e: e.kind),
        ("spot_register_metrics", MetricRegistry, catalogue.metric_entries, lambda e: e.label),
    ]
    for hook_name, registry_type, table, key in hooks:
        for plugin, registry, failure in _call_hook(manager, hook_name, registry_type):
            if plugin in catalogue.broken:
                continue
            problem = failure or _merge(table, registry.entries, key)
            if problem is not None:
                reject(plugin, problem)
    return catalogue


def _merge(
    target: dict[Any, Any], entries: list[Any], key: Callable[[Any], Any]
) -> Exception | None:
    """Merge one plugin's entries, all or nothing; a clash names both plugins."""
    for entry in entries:
        existing = target.get(key(entry))
        if existing is not None:
            return DuplicateNameError(entry.what, entry.label, existing.plugin, entry.plugin)
    for entry in entries:
        target[key(entry)] = entry
    return None


_lock = threading.Lock()
_default: Catalogue | None = None


def get_catalogue() -> Catalogue:
    """The catalogue of the installed plugins, loaded on first use."""
    global _default
    with _lock:
        if _default is None:
            _default = build_catalogue()
        return _default


def metric_table() -> MetricTable:
    """The metrics in effect: the built-in ones and those the installed plugins
    registered (``spot_register_metrics``)."""
    return get_catalogue().metrics


@contextmanager
def use_catalogue(catalogue: Catalogue) -> Iterator[Catalogue]:
    """Make ``catalogue`` the default within a ``with`` block (for tests and tools)."""
    global _default
    with _lock:
        previous, _default = _default, catalogue
    try:
        yield catalogue
    finally:
        with _lock:
            _default = previous
