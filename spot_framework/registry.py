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
import threading
import traceback
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import pluggy

from spot_framework import hookspecs
from spot_framework.entries import DatasetEntry as DatasetEntry

# the entries and the registries plugins fill, re-exported where they were first defined
from spot_framework.entries import DatasetFactory as DatasetFactory
from spot_framework.entries import DatasetRegistry as DatasetRegistry
from spot_framework.entries import MethodEntry as MethodEntry
from spot_framework.entries import MethodRegistry as MethodRegistry
from spot_framework.entries import MetricEntry as MetricEntry
from spot_framework.entries import MetricRegistry as MetricRegistry
from spot_framework.entries import StageEntry as StageEntry
from spot_framework.entries import StageRegistry as StageRegistry
from spot_framework.errors import DuplicateNameError, PluginError, UnknownNameError, UsageError
from spot_framework.stages import STAGE_KINDS, StageKind

AUTOLOAD_ENV = "SPOT_FRAMEWORK_DISABLE_PLUGIN_AUTOLOAD"
BGSLIBRARY_METHODS = frozenset(
    {
        "asbl", "bgs-sigma-delta", "bgs-vibe", "lobster", "lobster+reg", "pawcs",
        "pawcs+reg", "pbas", "pbas+reg", "subsense", "subsense+reg", "two-points",
    }
)  # fmt: skip
"""The methods of the optional BGSLibrary plugin (``plugins/bgslibrary``), named when
one is asked for without it (a test holds this to the plugin's own method files)."""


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
