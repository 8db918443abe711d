"""Warnings on the command line: each one shown once per process, on one line.

Python shows a warning once per place in the code, but forgets what it has shown
whenever the warning filters change, and every ``warnings.catch_warnings()`` block
changes them (the scorers use one per sequence). A grid that validates the same
out-of-range value for each of its configurations would then repeat the same two
lines hundreds of times. The command line (and its pool workers) show each distinct
warning once instead, as ``warning: ...``, like its errors.

Library code is not affected: only :func:`show_each_warning_once` installs this, and
the command line and its workers call it.
"""

from __future__ import annotations

import sys
import warnings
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
