"""A sequence (or dataset) seen through a wrapper that changes a few of its
attributes and hands every other one to what it wraps (``window=N``,
``object_size=auto``)."""

from __future__ import annotations

from collections.abc import Iterator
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


class DatasetProxy(Proxy):
    """Wraps a dataset: its name is the dataset's, and each of its sequences is
    handed out through :meth:`wrap`."""

    @property
    def name(self) -> str:
        return str(self._inner.name)

    def wrap(self, sequence: Any) -> Any:
        """``sequence`` as this proxy hands it out."""
        return sequence

    def sequences(self) -> Iterator[Any]:
        for sequence in self._inner.sequences():
            yield self.wrap(sequence)
