"""Strict JSON for every file and ``--json`` output the project writes.

Python's ``json`` writes ``NaN``, ``Infinity`` and ``-Infinity`` by default, which
strict parsers (JavaScript's ``JSON.parse``, jq) reject. An undefined figure (MOTA of
a sequence with no ground truth, MOTP with no match) is written as ``null`` instead.
"""

from __future__ import annotations

import json
import math
from typing import Any


def finite_or_none(value: Any) -> Any:
    """``value`` with numpy scalars made Python ones and non-finite floats made ``None``,
    through dicts, lists and tuples."""
    if isinstance(value, dict):
        return {key: finite_or_none(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_none(item) for item in value]
    if type(value).__module__ == "numpy":  # an array or scalar (numpy not imported here)
        return finite_or_none(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(value: Any, **kwargs: Any) -> str:
    """``json.dumps`` that never writes ``NaN`` or ``Infinity`` (they become ``null``)."""
    default = kwargs.pop("default", None)

    def fallback(item: Any) -> Any:
        if default is None:
            raise TypeError(f"cannot serialise {type(item).__name__}")
        return finite_or_none(default(item))

    return json.dumps(finite_or_none(value), allow_nan=False, default=fallback, **kwargs)
