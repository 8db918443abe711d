"""The worker process: one BGSLibrary algorithm, fed frames over a pipe.

Run as ``python -m spot_bgslibrary.worker ALGORITHM`` (or ``--list``) with the current
directory a private folder holding ``config/ALGORITHM.xml``. The host
(:mod:`spot_bgslibrary.client`) starts one worker per stage and sequence, so that

- a crash (BGSLibrary aborts or segfaults on frames it does not expect) ends this
  process only, and the host fails the one cell, naming the algorithm;
- what BGSLibrary prints to the C-level standard output (every constructor and
  destructor does) goes to the host's log file, never into the host's output;
- the algorithms' random state (``rand()``, OpenCV's global RNG) starts afresh, so a
  cell's masks are the same run after run, whatever ran before it.

Frames and masks do not cross the pipe: they are in ``frames.bin`` in the folder,
memory-mapped by both sides (the frame's ``height x width x channels`` bytes, then the
mask's ``height x width``). The pipe carries the protocol (little-endian), every
message a 4-byte tag and a 4-byte length:

- worker -> host at start: ``REDY`` + JSON ``{"algorithms": [...]}``, or ``FAIL`` + text;
- host -> worker: ``FRAM`` + ``height, width, channels`` (3 x uint32): a frame is in
  ``frames.bin``;
- worker -> host: ``MASK`` (its mask is in ``frames.bin``, 1 foreground, 0 not), or
  ``FAIL`` + text (then the worker exits).

End of input (the host closed the pipe or died) ends the worker.
"""

from __future__ import annotations

import json
import mmap
import os
import struct
import sys
from typing import IO, Any

HEADER = struct.Struct("<4sI")
SHAPE = struct.Struct("<III")
BUFFER = "frames.bin"
"""The file, in the worker's folder, that holds a frame and then its mask."""

MISSING = (
    "BGSLibrary's Python module pybgs is not installed ({error}). Install it in two "
    "steps: (1) the system OpenCV it is built against: sudo apt-get install "
    "build-essential cmake libopencv-dev; (2) pip install bgslibrary==3.3.1 (or pip "
    "install plugins/bgslibrary from a spot-framework checkout, which depends on it)"
)


def send(stream: IO[bytes], tag: bytes, payload: bytes = b"") -> None:
    stream.write(HEADER.pack(tag, len(payload)) + payload)
    stream.flush()


def read_exactly(stream: IO[bytes], size: int) -> bytes | None:
    """``size`` bytes, or None at end of input (partial or not)."""
    chunks = []
    while size:
        chunk = stream.read(size)
        if not chunk:
            return None
        chunks.append(chunk)
        size -= len(chunk)
    return b"".join(chunks)


def algorithms(module: object) -> list[str]:
    """The algorithm classes a pybgs module holds (which depend on its OpenCV)."""
    return sorted(
        n for n in dir(module) if n[:1].isupper() and isinstance(getattr(module, n), type)
    )


def main(argv: list[str]) -> int:
    # the protocol keeps the pipes; fd 1 becomes stderr (the host's log) for C code
    channel_in = os.fdopen(os.dup(0), "rb", buffering=0)
    channel_out = os.fdopen(os.dup(1), "wb", buffering=0)
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    os.dup2(2, 1)
    sys.stdout = sys.stderr

    if len(argv) != 2:
        send(channel_out, b"FAIL", b"usage: python -m spot_bgslibrary.worker ALGORITHM|--list")
        return 2
    try:
        import numpy as np
        import pybgs
    except ImportError as error:
        send(channel_out, b"FAIL", MISSING.format(error=error).encode())
        return 3
    available = algorithms(pybgs)
    name = argv[1]
    if name == "--list":
        send(channel_out, b"REDY", json.dumps({"algorithms": available}).encode())
        return 0
    if name not in available:
        send(
            channel_out,
            b"FAIL",
            f"BGSLibrary's {name} is not in this pybgs (its algorithms depend on the "
            f"OpenCV it was built against); it has: {', '.join(available)}".encode(),
        )
        return 4
    model = getattr(pybgs, name)()
    send(channel_out, b"REDY", json.dumps({"algorithms": available}).encode())

    mapped: mmap.mmap | None = None
    frame: Any = None
    mask: Any = None
    shape = (0, 0, 0)
    while True:
        header = read_exactly(channel_in, HEADER.size + SHAPE.size)
        if header is None:
            return 0
        tag, _ = HEADER.unpack_from(header)
        if tag != b"FRAM":
            return 5
        if SHAPE.unpack_from(header, HEADER.size) != shape:  # the first frame, or a new size
            height, width, channels = shape = SHAPE.unpack_from(header, HEADER.size)
            frame = mask = None  # the views go before the map closes
            if mapped is not None:
                mapped.close()
            with open(BUFFER, "r+b") as file:
                mapped = mmap.mmap(file.fileno(), height * width * (channels + 1))
            frame = np.ndarray((height, width, channels), np.uint8, mapped)
            mask = np.ndarray((height, width), np.uint8, mapped, offset=frame.size)
        try:
            output = np.asarray(model.apply(frame))
        except Exception as error:  # pybgs turns C++ exceptions into Python ones
            send(channel_out, b"FAIL", f"{type(error).__name__}: {error}".encode())
            return 6
        if output.ndim == 3:  # some algorithms return the mask in three channels
            output = np.maximum(np.maximum(output[..., 0], output[..., 1]), output[..., 2])
        if output.shape != (height, width):
            got = "x".join(str(n) for n in output.shape[::-1])
            send(channel_out, b"FAIL", f"a mask of {got} for a {width}x{height} frame".encode())
            return 7
        # 255 is foreground; labels below 128 (127 marks shadow in some) are not
        np.greater_equal(output, 128, out=mask.view(bool))
        send(channel_out, b"MASK")


if __name__ == "__main__":
    sys.exit(main(sys.argv))
