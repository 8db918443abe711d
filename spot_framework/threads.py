"""A cell's thread budget, and a worker thread to overlap two parts of its work.

NumPy's array operations and OpenCV's functions release the GIL while they run, so
two parts of one cell's work run on two cores at once: :class:`Pipeline.run
<spot_framework.pipeline.Pipeline.run>` reads, preprocesses and registers frame
``t + 1`` on a :class:`Worker` while the later stages process frame ``t``.

The budget is OpenCV's thread count, ``cv2.getNumThreads()``: what ``--threads``
sets, and one per job when cells run in parallel (``--jobs N``), so a cell never
takes more cores than OpenCV's own calls would.
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any, TypeVar

R = TypeVar("R")


def budget() -> int:
    """Threads a cell may use: OpenCV's thread count, at most the machine's cores."""
    import cv2

    return max(1, min(cv2.getNumThreads(), os.cpu_count() or 1))


class Worker:
    """One daemon thread that runs the calls submitted to it, in order.

    A call's exception (``SystemExit`` and ``KeyboardInterrupt`` included) is kept in
    its future and raised by ``result()`` in the caller, with the call's traceback.
    The thread is a daemon: a call that never returns cannot keep the process from
    exiting (the caller's ``result()`` can still be interrupted by a signal, e.g. a
    cell's time limit).
    """

    def __init__(self, name: str = "spot-worker") -> None:
        self._calls: queue.SimpleQueue[tuple[Future[Any], Callable[[], Any]] | None] = (
            queue.SimpleQueue()
        )
        self._thread = threading.Thread(target=self._serve, name=name, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while (call := self._calls.get()) is not None:
            future, function = call
            try:
                future.set_result(function())
            except BaseException as error:  # noqa: BLE001 - handed to the caller
                future.set_exception(error)

    def submit(self, function: Callable[[], R]) -> Future[R]:
        future: Future[R] = Future()
        self._calls.put((future, function))
        return future

    def close(self, wait: bool = True) -> None:
        """Stop after the calls already submitted; with ``wait``, until they end."""
        self._calls.put(None)
        if wait:
            self._thread.join()
