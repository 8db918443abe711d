"""The grammar of the command line's lists of specs.

A list is comma-separated, and a method's or a dataset's spec may carry its own
comma-separated ``key=value`` options (``fd:background.threshold=20,background.k=3``,
``synthetic-viso:frames=30,size=128``): a comma followed by ``name=`` or
``kind.field=`` continues the spec before it instead of starting a new one.
"""

from __future__ import annotations

import re

_NEXT_SPEC = re.compile(r",(?![a-z_]+\.[a-z_][a-z0-9_]*=)(?![a-z_][a-z0-9_]*=)")


def split_specs(text: str) -> list[str]:
    """``"spot,fd:background.threshold=20,background.k=3,mog2"`` -> three specs."""
    return [part.strip() for part in _NEXT_SPEC.split(text) if part.strip()]
