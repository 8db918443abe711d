"""Writing results safely: atomic writes and the lock a command holds on its ``--out``.

Every file a command writes goes through :func:`atomic_write` (or
:func:`atomic_open` for writers that stream): it is written under a temporary name
in the same folder, one per process (``.NAME.PID.tmp``), then renamed over the
target. A reader never sees half a file, a killed process leaves at most a
temporary file that nothing takes as finished, and two processes never share one.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import platform
import re
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from spot_framework.errors import UsageError


def temporary_path(path: Path, *, keep_suffix: bool = False) -> Path:
    """This process's temporary name for ``path``: ``.NAME.PID.tmp`` beside it.

    ``keep_suffix``: ``.STEM.PID.tmp.SUFFIX``, for writers that choose a format by
    the file's suffix (OpenCV's video writer).
    """
    if keep_suffix:
        return path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


_TEMPORARY = re.compile(r"^\..+\.\d+\.tmp(\.[^.]+)?$")


def sweep_temporaries(folder: Path) -> int:
    """Remove the temporary files (:func:`temporary_path`'s names) under ``folder``;
    how many. Call it only holding ``folder``'s lock (:func:`locked`): then no other
    process writes there, and any temporary is one a killed process left."""
    removed = 0
    if not folder.is_dir():
        return 0
    for path in folder.rglob(".*"):
        if path.is_file() and _TEMPORARY.match(path.name):
            path.unlink(missing_ok=True)
            removed += 1
    return removed


@contextlib.contextmanager
def atomic_open(path: Path, mode: str = "w", **options: Any) -> Iterator[IO[Any]]:
    """A handle on ``path``'s temporary file; renamed over ``path`` if the block ends
    without an error, removed if it raises. Parent folders are made."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = temporary_path(path)
    if "b" not in mode:
        options.setdefault("encoding", "utf-8")
    try:
        with open(temporary, mode, **options) as handle:
            yield handle
        temporary.replace(path)
    finally:
        temporary.unlink(missing_ok=True)


def atomic_write(path: Path, content: str | bytes) -> None:
    """``path`` holds ``content`` whole, or keeps what it held before."""
    with atomic_open(path, "wb" if isinstance(content, bytes) else "w") as handle:
        handle.write(content)


def save_figure(figure: Any, path: Path, **options: Any) -> None:
    """A Matplotlib figure saved to ``path`` whole (the format from its suffix)."""
    options.setdefault("format", path.suffix.lstrip(".") or "png")
    with atomic_open(path, "wb") as handle:
        figure.savefig(handle, **options)


@contextlib.contextmanager
def locked(out: Path, command: str = "run") -> Iterator[None]:
    """Hold ``out/.lock`` while a command writes to ``out``: a second command on the
    same folder is refused at once (naming the process that holds it) instead of
    corrupting the first's files. ``out`` is made if it does not exist; one that
    cannot be made or written is a usage error naming it."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        handle = open(out / ".lock", "a+", encoding="utf-8")  # noqa: SIM115 (closed below)
    except (NotADirectoryError, FileExistsError):
        raise UsageError(f"--out {out}: a file is in the way (not a folder)") from None
    except PermissionError:
        raise UsageError(f"--out {out}: no permission to write there") from None
    except OSError as error:
        raise UsageError(f"--out {out}: cannot be written ({error.strerror})") from None
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        with handle:
            yield
        return
    with handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            raise UsageError(
                f"--out {out} is in use by another spot-bench command ({holder}); wait for "
                "it, or choose another --out"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()} on {platform.node()}, spot-bench {command}\n")
        handle.flush()
        try:
            yield
        finally:
            handle.seek(0)
            handle.truncate()
            fcntl.flock(handle, fcntl.LOCK_UN)


def slug(text: str) -> str:
    """A file-system-safe name for a label or spec, one per text.

    A text that is already a safe name of at most 80 characters is its own name;
    any other keeps a readable prefix and adds a hash of the whole text, so that two
    labels differing only past the cut, or only in replaced characters, never share
    a file.
    """
    cleaned = re.sub(r"[^A-Za-z0-9._+-]+", "_", text).strip("_")
    if cleaned == text and 0 < len(text) <= 80:
        return text
    digest = hashlib.sha256(text.encode()).hexdigest()[:10]
    return f"{cleaned[:60]}-{digest}" if cleaned else digest
