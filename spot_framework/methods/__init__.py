"""Methods as data: a method is a composition of stages, written as a TOML file.

A method file::

    name = "fd"
    description = "Frame differencing with morphology and connected components"

    [preprocessor]
    use = "generic.gray"

    [background]
    use = "baseline.frame_difference"
    threshold = 20          # the rest of the table is the stage's config

    [space]                 # optional: tunable parameters and their ranges
    "background.threshold" = { min = 5, max = 60, step = 5 }
    "denoiser.kernel" = [3, 5, 7]

    [scale]                 # optional: values that follow the objects' size
    reference = 6           # the object size, px, the values above are for
    lengths = ["denoiser.kernel"]  # scaled by object_size / reference on each sequence

Unset kinds use the identity stage (``generic.identity``). A method is validated in
two phases: the file's shape (:func:`read_method_file`), then each stage's ``Config``
and the ``[space]`` against those configs (:func:`resolve`). Errors name the file,
the line where one can be found, the stage and the field.

The package's modules: :mod:`~spot_framework.methods.spec` (the file and its
shape, overrides parsed) and :mod:`~spot_framework.methods.method` (resolution, the
checks across stages, loading and running). Everything public is here.
"""

from spot_framework.methods.method import (
    COVERAGE_COMBINATIONS,
    Method,
    ResolvedStage,
    load_method,
    method_spec,
    resolve,
    run_method,
)
from spot_framework.methods.spec import (
    IDENTITY_STAGE,
    MethodSpec,
    Source,
    StageSpec,
    parse_method,
    parse_overrides,
    read_method_file,
)

# the design-space API, re-exported where it was first defined
from spot_framework.spaces import SPACE_LIMIT, ParamRange, SpaceGrid, space_grid, space_size

__all__ = [
    "COVERAGE_COMBINATIONS",
    "IDENTITY_STAGE",
    "SPACE_LIMIT",
    "Method",
    "MethodSpec",
    "ParamRange",
    "ResolvedStage",
    "Source",
    "SpaceGrid",
    "StageSpec",
    "load_method",
    "method_spec",
    "parse_method",
    "parse_overrides",
    "read_method_file",
    "resolve",
    "run_method",
    "space_grid",
    "space_size",
]
