"""Warnings on the command line: each one shown once per process, on one line.

Python shows a warning once per place in the code, but forgets what it has shown
whenever the warning filters change, and every ``warnings.catch_warnings()`` block
changes them (the scorers use one per sequence). A grid that validates the same
out-of-range value for each of its configurations would then repeat the same two
lines hundreds of times. The command line (and its pool workers) show each distinct
warning once instead, as ``warning: ...``, like its errors.

Library code is not affected: only :func:`show_each_warning_once` installs this, and
the command line and its workers call it.

Jobs on a process pool or a Dask cluster send their warnings back with their results
(:func:`call_relaying_warnings`, :func:`relay`): the caller shows them once, on its
own stderr, not once per worker on theirs.
"""

from __future__ import annotations

import pickle
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TextIO

_SHOWN: set[tuple[type[Warning], str]] = set()


def format_warning(message: Warning | str, category: type[Warning]) -> str:
    """One line: ``warning: TEXT``, with the category unless it is a plain UserWarning."""
    kind = "" if category is UserWarning else f"{category.__name__}: "
    return f"warning: {kind}{message}"


def _show_once(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: TextIO | None = None,
    line: str | None = None,
) -> None:
    key = (category, str(message))
    if key in _SHOWN:
        return
    _SHOWN.add(key)
    stream: Any = file if file is not None else sys.stderr
    if stream is None:  # no stderr at all (pythonw, some daemons): nowhere to show it
        return
    try:
        stream.write(format_warning(message, category) + "\n")
    except OSError:  # stderr closed (a broken pipe): dropped, as Python's own showwarning does
        return


def show_each_warning_once() -> None:
    """Show each distinct warning of this process once from now on (each call starts
    afresh: a command run twice in one process shows its warnings twice)."""
    _SHOWN.clear()
    warnings.showwarning = _show_once


# -- warnings from pool and cluster workers -----------------------------------------

WarningRecord = tuple[type[Warning], str, str, int]
"""category, message, file, line"""


@dataclass(frozen=True)
class Relayed:
    """A job's result, with the distinct warnings it raised in its worker."""

    value: Any
    warnings: tuple[WarningRecord, ...]


def _portable(category: type[Warning], message: str) -> tuple[type[Warning], str]:
    """``category`` if the caller's process can unpickle it, else UserWarning with the
    class's name in the text (a class that cannot be found by its name would fail the
    whole result)."""
    try:
        pickle.dumps(category)
    except (pickle.PicklingError, AttributeError, TypeError):
        return UserWarning, f"{category.__name__}: {message}"
    return category, message


def call_relaying_warnings(fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Relayed:
    """Run a job in a worker; the warnings it raises travel back with its result.

    Pool and cluster workers would otherwise write them to their own stderr, each
    worker once, across the caller's progress display (a Dask worker to its log,
    where the user never sees them). :func:`relay` shows them in the caller. A job
    that raises shows its warnings in the worker, as before, and its error travels.
    """
    caught: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            value = fn(*args, **kwargs)
    except BaseException:
        for w in caught:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
        raise
    records: dict[WarningRecord, None] = {}
    for w in caught:
        category, message = _portable(w.category, str(w.message))
        records.setdefault((category, message, w.filename, w.lineno))
    return Relayed(value, tuple(records))


def relay(result: Relayed, registry: dict[Any, Any]) -> Any:
    """A worker's result: its warnings issued here, through this process's filters and
    ``registry`` (one per run: each distinct warning once), then its value."""
    for category, message, filename, lineno in result.warnings:
        warnings.warn_explicit(message, category, filename, lineno, registry=registry)
    return result.value
