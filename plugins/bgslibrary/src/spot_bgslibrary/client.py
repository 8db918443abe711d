"""The host's side of a worker: start it, feed it frames, turn its failures into errors."""

from __future__ import annotations

import importlib.util
import json
import mmap
import shutil
import signal
import subprocess
import sys
import tempfile
import weakref
from pathlib import Path
from typing import IO, Any

import numpy as np

from spot_bgslibrary.worker import BUFFER, HEADER, MISSING, SHAPE, read_exactly
from spot_framework.errors import PluginError

LOG_TAIL = 600
"""Characters of the worker's log quoted in an error."""


class BgsLibraryError(PluginError):
    """BGSLibrary is missing, refused a frame, or its worker ended: the cell fails."""


def require_pybgs() -> None:
    """Raise the two-step install message if ``pybgs`` cannot be found (not imported:
    the host never loads BGSLibrary's OpenCV)."""
    if importlib.util.find_spec("pybgs") is None:
        raise BgsLibraryError(MISSING.format(error="no module named 'pybgs'"))


def _command(argument: str) -> list[str]:
    return [sys.executable, "-m", "spot_bgslibrary.worker", argument]


def available_algorithms() -> list[str]:
    """The algorithms this machine's pybgs holds, asked of a worker process."""
    require_pybgs()
    with tempfile.TemporaryDirectory(prefix="spot-bgslibrary-") as folder:
        done = subprocess.run(
            _command("--list"), cwd=folder, capture_output=True, stdin=subprocess.DEVNULL
        )
    if len(done.stdout) < HEADER.size:
        raise BgsLibraryError(f"the BGSLibrary worker failed: {done.stderr.decode()[-LOG_TAIL:]}")
    tag, _ = HEADER.unpack_from(done.stdout)
    payload = done.stdout[HEADER.size :].decode()
    if tag != b"REDY":
        raise BgsLibraryError(payload)
    names: list[str] = json.loads(payload)["algorithms"]
    return names


def _wait(process: subprocess.Popen[bytes]) -> int:
    """The worker's exit status, once it has ended; one still running after 5 s (its
    input closed, or its output at its end) is killed."""
    try:
        return process.wait(timeout=5)
    except subprocess.TimeoutExpired:
        process.kill()
        return process.wait()


def _shutdown(process: subprocess.Popen[bytes], log: IO[bytes], folder: Path) -> None:
    """End a worker (closing its input ends it; a stuck one is killed) and remove its
    folder. Called once, from :meth:`Worker.close` or when the worker is collected."""
    for stream in (process.stdin, process.stdout):
        if stream is not None:
            stream.close()
    _wait(process)
    log.close()
    shutil.rmtree(folder, ignore_errors=True)


class Worker:
    """One BGSLibrary algorithm in its own process and folder.

    Parameters
    ----------
    algorithm
        The pybgs class name, e.g. ``"SuBSENSE"``.
    xml
        The text of ``config/<algorithm>.xml`` (see :func:`~spot_bgslibrary.algorithms.xml_text`).
    """

    def __init__(self, algorithm: str, xml: str) -> None:
        require_pybgs()
        self.algorithm = algorithm
        self.folder = Path(tempfile.mkdtemp(prefix="spot-bgslibrary-"))
        (self.folder / "config").mkdir()
        self.config_path = self.folder / "config" / f"{algorithm}.xml"
        self.config_path.write_text(xml)
        self._log = open(self.folder / "worker.log", "w+b")  # noqa: SIM115 (closed in _shutdown)
        self._process = subprocess.Popen(
            _command(algorithm),
            cwd=self.folder,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._log,
            bufsize=0,
            start_new_session=True,  # Ctrl-C is the host's to handle, not the worker's
        )
        self._close = weakref.finalize(self, _shutdown, self._process, self._log, self.folder)
        self._mapped: mmap.mmap | None = None
        self._frame: np.ndarray | None = None
        self._mask: np.ndarray | None = None
        self.frames = 0
        self.algorithms: list[str] = json.loads(self._receive(b"REDY"))["algorithms"]

    def apply(self, frame: np.ndarray) -> np.ndarray:
        """The bool foreground mask of one (height, width, 3) uint8 frame."""
        height, width, channels = frame.shape
        if self._frame is None or self._frame.shape != frame.shape:
            self._map(height, width, channels)
        assert self._frame is not None and self._mask is not None
        assert self._process.stdin is not None
        np.copyto(self._frame, frame)
        try:
            self._process.stdin.write(
                HEADER.pack(b"FRAM", SHAPE.size) + SHAPE.pack(height, width, channels)
            )
        except BrokenPipeError:
            self._receive(b"MASK")  # raises: the worker has ended
        self._receive(b"MASK")
        self.frames += 1
        return self._mask.view(bool).copy()

    def _map(self, height: int, width: int, channels: int) -> None:
        """(Re)make ``frames.bin`` for frames of this shape, mapped here too."""
        self._release()
        size = height * width * (channels + 1)
        with open(self.folder / BUFFER, "w+b") as file:
            file.truncate(size)
            self._mapped = mmap.mmap(file.fileno(), size)
        self._frame = np.ndarray((height, width, channels), np.uint8, self._mapped)
        self._mask = np.ndarray((height, width), np.uint8, self._mapped, offset=self._frame.size)

    def _release(self) -> None:
        self._frame = self._mask = None  # the views go before the map closes
        if self._mapped is not None:
            self._mapped.close()
            self._mapped = None

    def _receive(self, expected: bytes) -> bytes:
        assert self._process.stdout is not None
        header = read_exactly(self._process.stdout, HEADER.size)
        if header is not None:
            tag, size = HEADER.unpack(header)
            payload = read_exactly(self._process.stdout, size)
            if payload is not None and tag == expected:
                return payload
            if payload is not None and tag == b"FAIL":
                self.close()
                raise BgsLibraryError(
                    f"BGSLibrary's {self.algorithm} failed on frame {self.frames + 1}: "
                    f"{payload.decode(errors='replace')}"
                )
        raise BgsLibraryError(self._ended())

    def _ended(self) -> str:
        """What to say of a worker that stopped answering."""
        code = _wait(self._process)
        if code < 0:
            try:
                how = f"was killed by {signal.Signals(-code).name}"
            except ValueError:
                how = f"was killed by signal {-code}"
        else:
            how = f"exited with status {code}"
        self._log.flush()
        self._log.seek(0)
        tail = self._log.read().decode(errors="replace").strip()[-LOG_TAIL:]
        self.close()
        message = (
            f"BGSLibrary's {self.algorithm} {how} on frame {self.frames + 1} "
            "(its own process: nothing else was affected)"
        )
        return message + (f"; its last output: {tail}" if tail else "")

    def close(self) -> None:
        """End the worker and remove its folder (safe to call twice)."""
        self._release()
        self._close()

    def __enter__(self) -> Worker:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
