"""The ``spot_stages`` plugin: registers the generic stages and Spot's."""

from __future__ import annotations

from pathlib import Path

from spot_framework.hookspecs import hookimpl
from spot_framework.registry import MethodRegistry, StageRegistry
from spot_stages.components import Components
from spot_stages.gray import Gray
from spot_stages.identity import IDENTITY_STAGES
from spot_stages.iou_tracker import IouTracker
from spot_stages.morphology import Morphology

METHODS = Path(__file__).parent / "methods"


@hookimpl
def spot_register_stages(registry: StageRegistry) -> None:
    for stage in (*IDENTITY_STAGES, Gray, Morphology, Components, IouTracker):
        registry.add(stage)


@hookimpl
def spot_register_methods(registry: MethodRegistry) -> None:
    for path in sorted(METHODS.glob("*.toml")):
        registry.add_file(path)
