"""The ``spot_stages`` plugin: registers Spot's stages and methods."""

from __future__ import annotations

from pathlib import Path

from spot_framework.hookspecs import hookimpl
from spot_framework.registry import MethodRegistry, StageRegistry
from spot_stages.contours import Contours
from spot_stages.dbscan import Dbscan
from spot_stages.history import History
from spot_stages.homography import Homography
from spot_stages.particle_filter import ParticleFilter
from spot_stages.preprocess import BlurGray

METHODS = Path(__file__).parent / "methods"


@hookimpl
def spot_register_stages(registry: StageRegistry) -> None:
    for stage in (BlurGray, Homography, History, Dbscan, Contours, ParticleFilter):
        registry.add(stage)


@hookimpl
def spot_register_methods(registry: MethodRegistry) -> None:
    for path in sorted(METHODS.glob("*.toml")):
        registry.add_file(path)
