"""Every hook a spot-framework plugin can implement.

A plugin is a module (or object) found through the entry-point group
``spot_framework.plugins``. It implements any of the hooks below with the
:data:`hookimpl` marker; each hook receives a typed registry and calls ``add`` on it::

    from spot_framework import hookimpl

    @hookimpl
    def spot_register_stages(registry):
        registry.add(MyDenoiser)

Each plugin's registrations are gathered on their own and merged only when all of
them are valid, so one broken plugin never leaves half of itself behind.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pluggy

if TYPE_CHECKING:
    from spot_framework.entries import (
        DatasetRegistry,
        MethodRegistry,
        MetricRegistry,
        StageRegistry,
    )

PROJECT_NAME = "spot_framework"
ENTRY_POINT_GROUP = "spot_framework.plugins"

hookspec = pluggy.HookspecMarker(PROJECT_NAME)
hookimpl = pluggy.HookimplMarker(PROJECT_NAME)


@hookspec
def spot_register_stages(registry: StageRegistry) -> None:
    """Register pipeline stage classes.

    Called once per plugin when the plugins are loaded. Call
    ``registry.add(StageClass)`` for each stage; the class's ``name`` and ``kind``
    say where it goes. A name another plugin already registered for the same kind is
    an error that names both plugins.
    """


@hookspec
def spot_register_methods(registry: MethodRegistry) -> None:
    """Register methods: compositions of stages, as TOML files or ``MethodSpec``.

    Called once per plugin after every plugin's stages are registered. Call
    ``registry.add_file(path)`` for a method file, or ``registry.add(spec)``.
    Stage names in a method are checked when the method is loaded, not here.
    """


@hookspec
def spot_register_datasets(registry: DatasetRegistry) -> None:
    """Register dataset kinds: ``registry.add(kind, factory, description=...)``.

    ``factory(argument, options)`` receives the parts of a dataset spec string
    ``KIND[:ARGUMENT][:key=value,...]`` and returns a ``Dataset``.
    """


@hookspec
def spot_register_metrics(registry: MetricRegistry) -> None:
    """Register metrics: ``registry.add(Metric(...))``
    (:class:`spot_framework.scoring.metrics.Metric`), or a score family:
    ``registry.add_family(family)`` (:class:`spot_framework.scoring.family.ScoreFamily`).

    A plugin's metric is computed from the detection counts (``from_counts``): for
    every sequence, every dataset line (from the pooled counts) and every sample of
    a tune. A family computes its metrics with per-frame state of its own, for the
    same three. A metric's ``show`` names the outputs it appears in (results.csv, the
    summary table, the report, evaluate, tune objectives, a study's rows), after the
    built-in metrics.
    """
