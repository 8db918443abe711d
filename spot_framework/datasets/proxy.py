"""A sequence (or dataset) seen through a wrapper that changes a few of its
attributes and hands every other one to what it wraps (``window=N``,
``object_size=auto``)."""

from __future__ import annotations

from typing import Any


class Proxy:
    """Wraps ``inner``; attributes it does not define are ``inner``'s. Two proxies are
    equal when they are of one type, wrap equal objects and have the same ``key()``."""

    _inner: Any

    def __init__(self, inner: Any) -> None:
        self._inner = inner

    def key(self) -> Any:
        """What, beside the wrapped object, tells two proxies of one type apart."""
        return None

    def __eq__(self, other: object) -> bool:
        return (
            type(other) is type(self) and self._inner == other._inner and self.key() == other.key()
        )

    def __hash__(self) -> int:
        return hash((type(self).__name__, self._inner, self.key()))

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name == "_inner":
            raise AttributeError(name)  # unpickling looks these up before they are set
        return getattr(self._inner, name)
