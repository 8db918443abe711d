"""The ``spot_bgslibrary`` plugin: registers the BGSLibrary stages and their methods.

Registering imports neither pybgs nor its OpenCV: a missing BGSLibrary is reported when
a stage first runs, by :func:`spot_bgslibrary.client.require_pybgs`.
"""

from __future__ import annotations

from pathlib import Path

from spot_bgslibrary.stages import STAGES
from spot_framework.hookspecs import hookimpl
from spot_framework.registry import MethodRegistry, StageRegistry

METHODS = Path(__file__).parent / "methods"


@hookimpl
def spot_register_stages(registry: StageRegistry) -> None:
    for stage in STAGES:
        registry.add(stage)


@hookimpl
def spot_register_methods(registry: MethodRegistry) -> None:
    for path in sorted(METHODS.glob("*.toml")):
        registry.add_file(path)
