"""Keep freed frame-sized buffers in the process instead of handing them back.

Every stage allocates frame-sized temporaries (a 1024x1024 mask is 1 MiB). glibc's
malloc serves blocks that large with ``mmap`` and returns them with ``munmap`` when
they are freed, so the next frame's buffers are fresh pages that the kernel must
fault in and zero: thousands of page faults per frame (about 1,500 per 512 px frame
of Spot, 8x fewer with this setting; the time saved was within the noise of the
machine it was measured on, see benchmarks/RESULTS.md).

:func:`reuse_freed_memory` raises malloc's ``mmap`` threshold to its maximum (32 MiB)
and its trim threshold to 1 GiB, so frame buffers come from the heap and freed ones
are reused. The process keeps the memory it has peaked at (it would reuse it on the
next frame anyway). It is called by the command line and by every runner job; set
``SPOT_FRAMEWORK_MALLOC=system`` to leave malloc alone. It does nothing where the C
library is not glibc.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 32 * 1024 * 1024  # glibc's ceiling on 64-bit systems
TRIM_THRESHOLD = 1024 * 1024 * 1024

_configured: bool | None = None


def reuse_freed_memory() -> bool:
    """Configure glibc's malloc once per process; ``True`` if it took effect."""
    global _configured
    if _configured is not None:
        return _configured
    _configured = False
    if os.environ.get("SPOT_FRAMEWORK_MALLOC", "").lower() == "system":
        return False
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # musl and others: no mallopt
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    _configured = bool(
        mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) and mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD)
    )
    return _configured
