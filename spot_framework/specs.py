"""The grammar of the command line's specs, in one place.

- A **list** of specs is comma-separated, and a spec may carry its own
  comma-separated options: a comma followed by ``name=`` or ``kind.field=``
  continues the spec before it instead of starting a new one
  (``fd:background.threshold=20,background.k=3,mog2`` is two methods).
- A **method** spec is ``NAME[:kind.field=value,...]``: its overrides are split at
  the commas before each ``kind.field=`` (:func:`split_overrides`); values are TOML.
- A **dataset** spec is ``KIND[:ARGUMENT][:key=value,...]`` (:func:`parse_dataset`):
  the options follow the last ``:`` and are ``key=value`` pairs joined by ``,``.
- A **sweep** is ``KEY=V1,V2,...`` (:func:`parse_sweep`): the dataset once per value,
  each value added to the dataset's options (:func:`with_option`).
- A **name list** (objectives, surrogates, column patterns) is plain comma-separated
  names (:func:`split_names`); an **assignment** is ``KEY=VALUE``
  (:func:`split_assignment`: overrides, ``--group``); a **protocol** is
  ``KIND[:VALUE]`` (:func:`split_protocol`).

Nothing outside this module splits a spec string (``tests/test_structure.py``).
"""

from __future__ import annotations

import re

from spot_framework.errors import UsageError

_NEXT_SPEC = re.compile(r",(?![a-z_]+\.[a-z_][a-z0-9_]*=)(?![a-z_][a-z0-9_]*=)")

OVERRIDE_KEY = r"[a-z_]+\.[a-z_][a-z0-9_]*"
"""A method override's key: a stage kind, then one of its fields (which may hold
digits)."""

_NEXT_OVERRIDE = re.compile(rf",(?=\s*{OVERRIDE_KEY}\s*=)")


def split_specs(text: str) -> list[str]:
    """``"spot,fd:background.threshold=20,background.k=3,mog2"`` -> three specs.

    A comma inside brackets or quotes (a list value:
    ``fd:denoiser.operations=["open","close"]``) never splits."""
    parts, start, depth, quote = [], 0, 0, ""
    for index, char in enumerate(text):
        if quote:
            quote = "" if char == quote else quote
        elif char in "\"'":
            quote = char
        elif char in "[{(":
            depth += 1
        elif char in "]})":
            depth = max(depth - 1, 0)
        elif char == "," and depth == 0 and _NEXT_SPEC.match(text, index):
            parts.append(text[start:index])
            start = index + 1
    parts.append(text[start:])
    return [part.strip() for part in parts if part.strip()]


def split_names(text: str) -> list[str]:
    """``"precision, recall,"`` -> ``["precision", "recall"]`` (blanks dropped)."""
    return [name.strip() for name in text.split(",") if name.strip()]


def split_assignment(text: str) -> tuple[str, str] | None:
    """``"KEY=VALUE"`` -> ``(KEY, VALUE)``, both stripped; None without an ``=``."""
    key, sep, value = text.partition("=")
    return (key.strip(), value.strip()) if sep else None


def split_method(text: str) -> tuple[str, str]:
    """``"NAME[:kind.field=value,...]"`` -> the name and its overrides' text."""
    name, _, overrides = text.partition(":")
    return name, overrides


def split_protocol(text: str) -> tuple[str, str]:
    """``"iou:0.5"`` -> ``("iou", "0.5")``; ``"final"`` -> ``("final", "")``."""
    kind, _, value = text.partition(":")
    return kind, value


def dataset_kind(spec: str) -> str:
    """A dataset spec's kind (what comes before its first ``:``)."""
    return spec.partition(":")[0]


def split_overrides(text: str) -> list[str]:
    """``"background.s=48,denoiser.eps=2.5"`` -> its ``kind.field=value`` parts (a
    value may hold commas: ``regions.sizes=[1,2]``)."""
    return _NEXT_OVERRIDE.split(text)


def parse_dataset(text: str) -> tuple[str, str | None, dict[str, str]]:
    """``KIND[:ARGUMENT][:key=value,...]`` -> the kind, the argument, the options."""
    kind, _, rest = text.partition(":")
    if not kind:
        raise UsageError(f"dataset spec {text!r}: missing the kind before ':'")
    argument: str | None = rest or None
    options: dict[str, str] = {}
    if rest:
        head, sep, tail = rest.rpartition(":")
        candidate = tail if sep else rest
        if "=" in candidate:
            argument = head if sep else None
            for item in candidate.split(","):
                key, eq, value = item.partition("=")
                if not eq or not key.strip():
                    raise UsageError(f"dataset spec {text!r}: option {item!r} must be key=value")
                options[key.strip()] = value.strip()
    return kind, argument or None, options


def format_dataset(kind: str, argument: str | None, options: dict[str, str]) -> str:
    """The spec :func:`parse_dataset` reads back as ``kind``, ``argument``, ``options``."""
    text = kind if argument is None else f"{kind}:{argument}"
    if options:
        text += ":" + ",".join(f"{key}={value}" for key, value in options.items())
    return text


def with_option(spec: str, key: str, value: str) -> str:
    """A dataset spec with one more option (``key=value``)."""
    tail = spec.rsplit(":", 1)[-1] if ":" in spec else ""
    return f"{spec},{key}={value}" if "=" in tail else f"{spec}:{key}={value}"


def parse_sweep(text: str) -> tuple[str, list[str]]:
    """``KEY=V1,V2,...`` -> the key and its values."""
    key, sep, values = text.partition("=")
    if not sep or not key or not values.strip(","):
        raise UsageError(f"--sweep {text!r}: write KEY=V1,V2,... (e.g. contrast=0.4,0.7,1)")
    return key, [v for v in values.split(",") if v]
