"""The ``spot_baselines`` plugin: registers the baseline stages and methods."""

from __future__ import annotations

from pathlib import Path

from spot_baselines.frame_difference import FrameDifference
from spot_baselines.opencv_models import Knn, Mog2
from spot_baselines.sigma_delta import SigmaDelta
from spot_baselines.sort import Sort
from spot_baselines.vibe import Vibe
from spot_framework.hookspecs import hookimpl
from spot_framework.registry import MethodRegistry, StageRegistry

METHODS = Path(__file__).parent / "methods"


@hookimpl
def spot_register_stages(registry: StageRegistry) -> None:
    for stage in (FrameDifference, Mog2, Knn, Vibe, SigmaDelta, Sort):
        registry.add(stage)


@hookimpl
def spot_register_methods(registry: MethodRegistry) -> None:
    for path in sorted(METHODS.glob("*.toml")):
        registry.add_file(path)
