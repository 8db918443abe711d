"""spot-framework: detect and track small, low-contrast moving objects.

The Python API in brief::

    import spot_framework as sf

    method = sf.load_method("fd", {"background.threshold": 25})
    for result in sf.run_method(method, frames):      # any iterable of uint8 images
        print(result.index, len(result.tracks))

    stage = sf.create_stage("denoiser", "generic.morphology", kernel=5)
    sf.list_stages()                                   # {kind: [names]}
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING, Any

from spot_framework.errors import ConfigError, PluginError, SpotError, UnknownNameError, UsageError

if TYPE_CHECKING:
    from spot_framework.hookspecs import hookimpl
    from spot_framework.methods import Method, MethodSpec, load_method, run_method
    from spot_framework.pipeline import FrameResult, Pipeline
    from spot_framework.stages import STAGE_KINDS, EmptyConfig, StageConfig, StageKind
    from spot_framework.types import Detections, Foreground, Frame, Motion, Tracks

# The rest of the API is imported on first use (PEP 562), so that ``import
# spot_framework`` (and the command line, which starts a process pool's fork server
# before anything heavy) does not pay for numpy and pydantic up front.
_LAZY = {
    "hookimpl": "spot_framework.hookspecs",
    **dict.fromkeys(
        ["Method", "MethodSpec", "load_method", "run_method"], "spot_framework.methods"
    ),
    **dict.fromkeys(["FrameResult", "Pipeline"], "spot_framework.pipeline"),
    **dict.fromkeys(
        ["STAGE_KINDS", "EmptyConfig", "StageConfig", "StageKind"], "spot_framework.stages"
    ),
    **dict.fromkeys(
        ["Detections", "Foreground", "Frame", "Motion", "Tracks"], "spot_framework.types"
    ),
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'spot_framework' has no attribute {name!r}")
    from importlib import import_module

    value = getattr(import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


try:
    __version__ = version("spot-framework")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

SCORING_VERSION = 2
"""Raised whenever the same cell would now score differently (2: ``final`` matched
one-to-one; CLEAR and identity metrics as TrackEval's). A run's cells and a tune's
samples scored under another are recomputed, never reused."""


def create_stage(kind: StageKind, name: str, **config: Any) -> Any:
    """Instantiate a registered stage with a validated config.

    Raises :class:`ConfigError` naming the stage and field for a bad config, and
    :class:`UnknownNameError` with close matches for an unknown name.
    """
    from pydantic import ValidationError

    from spot_framework.registry import get_catalogue

    entry = get_catalogue().stage(kind, name)
    try:
        validated = entry.cls.Config.model_validate(config)
    except ValidationError as error:
        item = error.errors()[0]
        field = ".".join(str(p) for p in item["loc"])
        raise ConfigError(f"{kind} stage {name!r}, field {field!r}: {item['msg']}") from None
    return entry.cls(validated)


def list_stages() -> dict[str, list[str]]:
    """The registered stage names, by kind."""
    from spot_framework.registry import get_catalogue
    from spot_framework.stages import STAGE_KINDS

    catalogue = get_catalogue()
    return {kind: [e.name for e in catalogue.stages_of(kind)] for kind in STAGE_KINDS}


__all__ = [
    "STAGE_KINDS",
    "ConfigError",
    "Detections",
    "EmptyConfig",
    "Foreground",
    "Frame",
    "FrameResult",
    "Method",
    "MethodSpec",
    "Motion",
    "Pipeline",
    "PluginError",
    "SpotError",
    "StageConfig",
    "StageKind",
    "Tracks",
    "UnknownNameError",
    "UsageError",
    "__version__",
    "create_stage",
    "hookimpl",
    "list_stages",
    "load_method",
    "run_method",
]
