"""The ``generic_stages`` plugin of the core: registers the ``generic.*`` stages."""

from __future__ import annotations

from spot_framework.generic.components import Components
from spot_framework.generic.flow import Flow
from spot_framework.generic.gray import Gray
from spot_framework.generic.identity import IDENTITY_STAGES
from spot_framework.generic.iou_tracker import IouTracker
from spot_framework.generic.morphology import Morphology
from spot_framework.hookspecs import hookimpl
from spot_framework.registry import StageRegistry


@hookimpl
def spot_register_stages(registry: StageRegistry) -> None:
    for stage in (*IDENTITY_STAGES, Gray, Morphology, Components, IouTracker, Flow):
        registry.add(stage)
