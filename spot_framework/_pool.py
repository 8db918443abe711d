"""How process-pool workers start, kept free of heavy imports.

The command line starts the fork server first thing (:func:`start_workers_early`), so
that its imports run on another core while this process imports and plans.
"""

from __future__ import annotations

import multiprocessing
from typing import Any

PRELOAD = "spot_framework._worker_preload"


def worker_context() -> Any:
    """``forkserver`` with the framework preloaded where available, else ``spawn``.

    A fork server imports numpy, OpenCV, the plugins and the scorers once; each
    worker is then a cheap fork of it, with none of the parent's threads (forking
    the parent itself would copy OpenCV's thread pool in a broken state).
    """
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload([PRELOAD])
    return context


def start_workers_early(executor: str | None, jobs: int) -> None:
    """Start the fork server now if the run will use a process pool.

    It returns at once; the server imports the framework in the background, and the
    pool's first workers fork from it when the cells are submitted (0.6 s sooner on
    this project's reference machine, see ``benchmarks/results/runner.md``).
    """
    if (executor or ("process" if jobs > 1 else "local")) != "process":
        return
    if worker_context().get_start_method() != "forkserver":
        return
    from multiprocessing import forkserver

    forkserver.ensure_running()
