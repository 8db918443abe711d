"""SIGTERM and SIGHUP handled as Ctrl-C is: what ``timeout`` and schedulers send, and
what a closed terminal sends."""

from __future__ import annotations

from typing import Any

from spot_framework.errors import ExitCode, UserInterrupt


class Terminated(UserInterrupt):
    """SIGTERM or SIGHUP: handled as Ctrl-C is, exit 143."""


def terminate(signum: int, frame: Any) -> None:
    """The SIGTERM and SIGHUP handler of the command line."""
    raise Terminated()


def interrupt_code(error: KeyboardInterrupt) -> int:
    """130 for Ctrl-C, 143 for SIGTERM."""
    return ExitCode.TERMINATED if isinstance(error, Terminated) else ExitCode.INTERRUPTED
