"""Errors meant for people: each says what was wrong, where, and what would be right."""

from __future__ import annotations

import contextlib
import difflib
import enum
from collections.abc import Iterable, Iterator
from typing import Any


class ExitCode(enum.IntEnum):
    """How ``spot-bench`` exits (the shell's conventions)."""

    OK = 0
    FAILED = 1
    """An error of the framework's own, or a cell or job that failed."""
    USAGE = 2
    """The request itself is wrong: a bad name, path, option or value."""
    INTERRUPTED = 130
    """Ctrl-C (128 + SIGINT)."""
    TERMINATED = 143
    """SIGTERM, from ``timeout`` or a scheduler (128 + SIGTERM)."""


class SpotError(Exception):
    """Base of every error the framework raises for a user's mistake.

    The CLI prints these as one message (no traceback) and exits with
    :attr:`exit_code`.
    """

    exit_code: int = ExitCode.FAILED


class UsageError(SpotError):
    """The request itself is wrong: a bad name, path, option or value."""

    exit_code = ExitCode.USAGE


class ConfigError(UsageError):
    """A method file, stage config or override is invalid."""


class UnknownNameError(UsageError, KeyError):
    """A stage, method or dataset name that nothing registered."""

    def __init__(
        self, what: str, name: str, known: Iterable[str], broken: dict[str, str] | None = None
    ) -> None:
        known = sorted(known)
        close = difflib.get_close_matches(name, known, n=3, cutoff=0.5)
        message = f"unknown {what} {name!r}"
        if close:
            message += f"; did you mean {', '.join(repr(c) for c in close)}?"
        elif known:
            message += f"; known: {', '.join(known)}"
        else:
            message += "; none are registered (is the plugin installed?)"
        if broken:  # what a broken plugin would have registered is missing too
            message += "; broken plugins (not loaded): " + "; ".join(
                f"{plugin}: {why}" for plugin, why in sorted(broken.items())
            )
        super().__init__(message)
        self.name = name
        self.close_matches = close

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class PluginError(SpotError):
    """A plugin could not be loaded or registered something invalid."""


class StageContractError(PluginError):
    """A stage returned what its kind's contract does not allow (an image or mask of
    another size than the frame's): its cell fails, naming the stage."""


class DuplicateNameError(PluginError):
    """Two plugins registered the same name."""

    def __init__(self, what: str, name: str, first: str, second: str) -> None:
        super().__init__(
            f"{what} {name!r} is registered by both plugin {first!r} and plugin {second!r}"
        )
        self.name = name
        self.plugins = (first, second)


class DataError(UsageError):
    """Input data (a file, a frame, a ground-truth line) is malformed."""


STAGE_FAILURES: tuple[type[BaseException], ...] = (Exception, SystemExit)
"""What a stage may raise that fails its own cell (or, in a tune, its configurations),
not the whole command: any exception, and ``SystemExit`` (a stage that calls
``sys.exit()``). A ``KeyboardInterrupt`` is the user's, unless the command line's
SIGINT handler is installed and did not raise it (see :func:`is_stage_failure`)."""


class DiskFullError(SpotError):
    """The disk (or quota) holding a command's output is full: the command stops, and
    says what it kept and how to resume."""


def disk_full(error: BaseException) -> bool:
    """Whether ``error`` is the system's "no space left" (or "quota exceeded")."""
    import errno

    return isinstance(error, OSError) and error.errno in (errno.ENOSPC, errno.EDQUOT)


class UserInterrupt(KeyboardInterrupt):
    """Ctrl-C (or SIGTERM, SIGHUP) as the command line's signal handlers raise it."""


def interrupt(signum: int, frame: object) -> None:
    """The command line's SIGINT handler: Ctrl-C raises :class:`UserInterrupt`."""
    raise UserInterrupt()


@contextlib.contextmanager
def interrupts_held() -> Iterator[list[KeyboardInterrupt]]:
    """Ctrl-C, SIGTERM and SIGHUP held back while the block runs (what must be written
    whole, such as a run's results and report): the list the block gets holds the
    interrupt the first of them would have raised, for the caller to act on after.

    Only signals whose handler is Python's are held (the command line's, or Python's
    own Ctrl-C); one left to the system, and any signal outside the main thread, keeps
    its way.
    """
    import signal
    import threading

    held: list[KeyboardInterrupt] = []
    if threading.current_thread() is not threading.main_thread():
        yield held
        return
    names = ("SIGINT", "SIGTERM", "SIGHUP")
    numbers = [getattr(signal, name) for name in names if hasattr(signal, name)]
    previous = {n: signal.getsignal(n) for n in numbers}

    def hold(signum: int, frame: Any) -> None:
        handler = previous[signum]
        try:
            handler(signum, frame)  # type: ignore[misc,operator]
        except KeyboardInterrupt as error:
            if not held:
                held.append(error)

    for number, handler in previous.items():
        if callable(handler):
            signal.signal(number, hold)
    try:
        yield held
    finally:
        for number, handler in previous.items():
            if callable(handler):
                signal.signal(number, handler)


def is_stage_failure(error: BaseException) -> bool:
    """Whether ``error``, raised while a stage ran, fails only its own cell (or
    configurations): one of :data:`STAGE_FAILURES`, or a ``KeyboardInterrupt`` no
    user sent (the command line's handler is installed, and it was not the one that
    raised it: a stage raised it). Anything else is the command's to handle."""
    if disk_full(error):  # the disk's, not the stage's: every later cell would fail too
        return False
    if isinstance(error, STAGE_FAILURES):
        return True
    if isinstance(error, KeyboardInterrupt) and not isinstance(error, UserInterrupt):
        import signal

        return signal.getsignal(signal.SIGINT) is interrupt
    return False
