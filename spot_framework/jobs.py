"""One job executor for ``run``, ``tune`` and ``study``.

A job is a module-level function and its arguments (picklable, for pools and
clusters). :class:`JobExecutor` runs jobs in this process (``local``), on a local
process pool (``process``) or on a Dask cluster (``dask://HOST:PORT``), and yields
each one as it finishes. It alone knows how:

- at most a window of jobs is in flight (a process pool: one per worker), and a
  worker that finishes a job takes the next job of the same group (the sequence it
  holds in memory) when there is one; the first jobs go to distinct groups;
- a worker that dies (a segfault, the out-of-memory killer) breaks a process pool
  and every job in flight with it: the pool is renewed, those jobs are run again one
  at a time, and one that dies alone is reported as died (:data:`WORKER_DIED`); a job
  whose Dask workers die each time Dask retries it is reported likewise
  (:data:`DASK_WORKER_DIED`); the other jobs go on;
- warnings raised in workers come back with their jobs' results and are shown here,
  each distinct one once per executor;
- each job runs with its OpenCV thread count set (one per job on a pool or cluster,
  unless told) and restored after it, in this process as in a worker;
- per-frame progress (:func:`report_progress`) reaches the caller's ``on_frame``
  from any of them.

Errors a job raises (not a dead worker: a bug) propagate to the caller.
"""

from __future__ import annotations

import concurrent.futures as futures
import contextlib
import importlib.util
import os
import queue
import threading
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

from spot_framework._pool import worker_context
from spot_framework._warnings import call_relaying_warnings, relay, show_each_warning_once
from spot_framework.errors import UsageError

WORKER_DIED = (
    "the worker process running this cell died (a crash inside a stage, or the process "
    "was killed, e.g. for want of memory); the cell was run again alone and died again"
)

DASK_WORKER_DIED = (
    "the Dask workers running this cell died each time it was tried (a crash inside a "
    "stage, or a worker killed for want of memory)"
)


@dataclass(frozen=True)
class Execution:
    """Where and how jobs run: the executor, how many at once, OpenCV threads each.

    ``threads`` ``None``: all cores for a job in this process, one for a job on a
    pool or cluster (the jobs share the cores).
    """

    executor: str = "local"
    jobs: int = 1
    threads: int | None = None
    timeout: float | None = None
    """Seconds a run's cell may take before it is stopped and failed (None: no limit)."""

    def __post_init__(self) -> None:
        if self.executor not in ("local", "process") and not self.executor.startswith("dask://"):
            raise UsageError(
                f"unknown executor {self.executor!r}: use local, process or dask://HOST:PORT"
            )
        if self.dask and not self.executor.removeprefix("dask://").strip():
            raise UsageError(f"--executor {self.executor!r}: write dask://HOST:PORT")
        if self.dask and importlib.util.find_spec("distributed") is None:
            # refused with the other options, before the command makes its folder
            raise UsageError(
                "--executor dask:// needs the optional extra: pip install 'spot-framework[dask]'"
            )
        if self.jobs < 1:
            raise UsageError(f"--jobs must be at least 1, not {self.jobs}")
        if self.timeout is not None and not (0 < self.timeout < float("inf")):
            raise UsageError(
                f"--cell-timeout must be a number of seconds above 0, not {self.timeout}"
            )

    @classmethod
    def from_cli(
        cls,
        executor: str | None,
        jobs: int,
        threads: int | None = None,
        timeout: float | None = None,
    ) -> Execution:
        """The command line's ``--executor`` (default: local, or process with
        ``--jobs`` > 1), ``--jobs``, ``--threads`` and ``--cell-timeout``."""
        return cls(executor or ("process" if jobs > 1 else "local"), jobs, threads, timeout)

    @property
    def inline(self) -> bool:
        """Jobs run one at a time in this process."""
        return self.executor == "local"

    @property
    def dask(self) -> bool:
        return self.executor.startswith("dask://")

    @property
    def job_threads(self) -> int | None:
        """OpenCV threads a job runs with (``None``: left as they are)."""
        if self.threads is not None:
            return self.threads
        return None if self.inline else 1


@dataclass(frozen=True)
class Job:
    """``fn(*args)``, named by ``key`` (unique among the jobs of one :meth:`run`).

    ``group``: jobs of one group (e.g. one sequence) go preferably to the worker that
    ran the last one, which still holds what they share.
    """

    key: str
    fn: Callable[..., Any]
    args: tuple[Any, ...] = ()
    group: str | None = None


@dataclass(frozen=True)
class Finished:
    """A job's outcome: its value, or why it has none (``died``: its worker died)."""

    job: Job
    value: Any = None
    died: str | None = None


@contextlib.contextmanager
def opencv_threads(count: int | None) -> Iterator[None]:
    """OpenCV's thread count set to ``count`` (``None``: unchanged), then restored."""
    import cv2

    before = cv2.getNumThreads()
    if count is not None:
        cv2.setNumThreads(count)
    try:
        yield
    finally:
        cv2.setNumThreads(before)


# -- progress -----------------------------------------------------------------------

_CHANNEL: Any = None
"""Where :func:`report_progress` sends to in this process: set by a pool worker's
start, or for the duration of an in-process or Dask job."""


def report_progress(key: str, done: int, total: int) -> None:
    """A job's progress (``done`` of ``total`` frames), for the caller's ``on_frame``."""
    if _CHANNEL is not None:
        _CHANNEL.put((key, done, total))


class _Callback:
    """Progress of a job in this process: the caller's callback, at once."""

    def __init__(self, on_frame: Callable[[str, int, int], None]) -> None:
        self.on_frame = on_frame

    def put(self, item: tuple[str, int, int]) -> None:
        self.on_frame(*item)


class DaskProgress:
    """Per-frame progress from Dask workers: a named ``distributed.Queue``.

    Workers put at most a few updates a second (every update crosses the scheduler);
    the last frame of a job is always sent.
    """

    interval = 0.25

    def __init__(self, name: str) -> None:
        self.name = name
        self._queue: Any = None
        self._last = 0.0

    @classmethod
    def create(cls) -> DaskProgress:
        import uuid

        progress = cls(f"spot-progress-{uuid.uuid4().hex}")
        progress._connect()
        return progress

    def _connect(self) -> Any:
        if self._queue is None:
            from distributed import Queue

            self._queue = Queue(self.name)  # type: ignore[no-untyped-call]
        return self._queue

    def __getstate__(self) -> dict[str, Any]:
        return {"name": self.name}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["name"])  # type: ignore[misc]

    def put(self, item: tuple[str, int, int]) -> None:
        import time

        now = time.monotonic()
        _, done, total = item
        if done < total and now - self._last < self.interval:
            return
        self._last = now
        self._connect().put(item)

    def drain(self) -> list[tuple[str, int, int]]:
        """Every update waiting (without blocking)."""
        return [tuple(item) for item in self._connect().get(batch=True)]


def _start_worker(channel: Any, parent: int | None = None) -> None:
    """A process worker's start: its progress channel, the command line's warnings, and
    a watch on ``parent`` (the command's process): a worker whose command died (a
    SIGKILL, the out-of-memory killer) ends itself within a second, rather than living
    on reparented to init."""
    global _CHANNEL
    _CHANNEL = channel
    show_each_warning_once()
    if parent is not None:
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _watch_parent(parent: int, every: float = 0.5) -> None:
    import time

    while _alive(parent):
        time.sleep(every)
    os._exit(1)  # nothing to clean up: the command that wanted the work is gone


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists and has not ended (one of another user's counts
    as existing). A command killed while whoever started it still reads its output
    pipes (``| tee``, ``subprocess.run(capture_output=True)``) stays a zombie until
    those pipes close, and the workers hold them open: a zombie has ended."""
    try:
        os.kill(pid, 0)  # only asks whether it is there
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as handle:
            state = handle.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):  # no /proc (not Linux), or gone since
        return True
    return state not in ("Z", "X")


def _call(fn: Callable[..., Any], args: tuple[Any, ...], threads: int | None, channel: Any) -> Any:
    """A job, where it runs: with its OpenCV threads, and its progress channel (a pool
    worker's own when ``channel`` is None)."""
    global _CHANNEL
    previous = _CHANNEL
    if channel is not None:
        _CHANNEL = channel
    try:
        with opencv_threads(threads):
            return fn(*args)
    finally:
        _CHANNEL = previous


@contextlib.contextmanager
def time_limit(seconds: float | None, error: Callable[[], BaseException]) -> Iterator[None]:
    """Stop what runs inside after ``seconds`` by raising ``error()`` in it (a SIGALRM
    timer: in this process's main thread only, which is where a run's cells and a pool
    worker's jobs run; elsewhere, or without ``seconds``, no limit). A stage stuck
    inside a C call that never returns to Python is not reached."""
    import signal

    if seconds is None or threading.current_thread() is not threading.main_thread():
        yield
        return

    def expired(signum: int, frame: Any) -> None:
        raise error()

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


# -- executors ----------------------------------------------------------------------


class InlineExecutor(futures.Executor):
    """Runs each job at submission, in this process."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> futures.Future[Any]:
        future: futures.Future[Any] = futures.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as error:  # noqa: BLE001 - handed to the caller via the future
            if isinstance(error, KeyboardInterrupt):
                raise
            future.set_exception(error)
        return future


def make_pool(
    name: str, jobs: int, channel: Any = None
) -> tuple[futures.Executor, Callable[[], None]]:
    """A pool or cluster executor, and how to release it.

    ``channel`` (a multiprocessing queue) is handed to process workers when they
    start, for per-frame progress.
    """
    if name == "process":
        pool = futures.ProcessPoolExecutor(
            max_workers=jobs,
            mp_context=worker_context(),
            initializer=_start_worker,
            initargs=(channel, os.getpid()),
        )
        return pool, lambda: _release_process_pool(pool)
    if name.startswith("dask://"):
        try:
            from distributed import Client
        except ImportError:
            raise UsageError(
                "--executor dask:// needs the optional extra: pip install 'spot-framework[dask]'"
            ) from None
        client: Any = Client(name.removeprefix("dask://"))  # type: ignore[no-untyped-call]
        executor: futures.Executor = client.get_executor()

        def release() -> None:
            # the jobs still queued or running are cancelled, not waited for: the pool
            # is released when its jobs are done, or when the command is interrupted
            executor.shutdown(wait=False)
            client.close()

        return executor, release
    raise UsageError(f"unknown executor {name!r}: use process or dask://HOST:PORT")


POOL_SHUTDOWN_WAIT = 30.0
"""Seconds a process pool's shutdown may take before its workers are killed."""


def _release_process_pool(pool: futures.ProcessPoolExecutor) -> None:
    """Shut a process pool down and wait for its workers; if they have not gone after
    :data:`POOL_SHUTDOWN_WAIT` seconds (once seen: a worker left waiting on its call
    queue after another was killed), kill them rather than hang the command."""
    closer = threading.Thread(
        target=pool.shutdown, kwargs={"wait": True, "cancel_futures": True}, daemon=True
    )
    closer.start()
    closer.join(timeout=POOL_SHUTDOWN_WAIT)
    if closer.is_alive():
        processes = getattr(pool, "_processes", None) or {}
        for process in list(processes.values()):
            process.kill()
        closer.join(timeout=5.0)


def killed_dask_worker(error: BaseException) -> bool:
    """Whether ``error`` is Dask's KilledWorker: the task's workers died as it ran."""
    kind = type(error)
    return kind.__name__ == "KilledWorker" and kind.__module__.startswith("distributed")


@dataclass
class _Flight:
    """The jobs of one :meth:`JobExecutor.run`: waiting, in flight, rerun alone."""

    waiting: list[Job]
    running: dict[futures.Future[Any], Job] = field(default_factory=dict)
    suspects: list[Job] = field(default_factory=list)  # in flight when a worker died
    alone: set[str] = field(default_factory=set)  # keys of the jobs being rerun alone


class JobExecutor:
    """Runs jobs on one :class:`Execution`; a context manager (the pool lives in it).

    ``on_frame(key, done, total)`` receives the jobs' :func:`report_progress`.
    """

    def __init__(
        self,
        execution: Execution,
        *,
        on_frame: Callable[[str, int, int], None] | None = None,
    ) -> None:
        self.execution = execution
        self.on_frame = on_frame
        self.shown: dict[Any, Any] = {}  # the workers' warnings, each shown here once
        self._pool: futures.Executor | None = None
        self._release: Callable[[], None] = lambda: None
        self._queue: Any = None  # a process pool's progress queue
        self._dask_progress: DaskProgress | None = None

    def __enter__(self) -> JobExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """The pool or client released, and the last progress updates given on. A
        process pool's are drained after its workers have ended: a worker's queue is
        written by a thread of its own, which may still hold the last updates when
        its job's result has arrived, and which flushes them before the worker exits."""
        opened = self._pool is not None
        if opened and self._dask_progress is not None:
            self._drain()  # a Dask queue lives on the scheduler: read it while it is there
        self._release()
        if opened and self._dask_progress is None:
            self._drain()
        self._pool = None
        self._release = lambda: None

    # -- the pool --

    def _open(self) -> futures.Executor:
        if self._pool is None:
            name = self.execution.executor
            if self.on_frame is not None and name == "process":
                # a fresh queue with each pool: a worker killed while it wrote to the
                # old one may have left its lock held, which would hang every writer
                self._queue = worker_context().Queue()
            self._pool, self._release = make_pool(name, self.execution.jobs, self._queue)
            if self.on_frame is not None and self.execution.dask and not self._dask_progress:
                self._dask_progress = DaskProgress.create()
        return self._pool

    def _renew(self) -> futures.Executor:
        self._release()
        self._pool = None
        return self._open()

    def _drain(self) -> None:
        if self.on_frame is None:
            return
        if self._dask_progress is not None:
            for item in self._dask_progress.drain():
                self.on_frame(*item)
            return
        while self._queue is not None:
            try:
                self.on_frame(*self._queue.get_nowait())
            except (queue.Empty, EOFError, OSError):
                return

    # -- running --

    def run(
        self, jobs: Iterable[Job], *, on_start: Callable[[Job], None] | None = None
    ) -> Iterator[Finished]:
        """Each job's outcome as it finishes (in this process: in order)."""
        todo = list(jobs)
        if self.execution.inline:
            channel = _Callback(self.on_frame) if self.on_frame is not None else None
            for job in todo:
                if on_start is not None:
                    on_start(job)
                yield Finished(job, _call(job.fn, job.args, self.execution.job_threads, channel))
            return
        yield from self._run_pooled(todo, on_start)
        self._drain()

    def _window(self, flight: _Flight) -> int:
        if flight.suspects or flight.alone:
            return 1
        return self.execution.jobs if self.execution.executor == "process" else len(flight.waiting)

    def _submit(
        self, flight: _Flight, previous: str | None, on_start: Callable[[Job], None] | None
    ) -> bool:
        """One more job in flight; ``False`` if the pool broke before it took it."""
        if flight.suspects:
            job = flight.suspects[0]
        else:
            busy = {j.group for j in flight.running.values()}
            same = [j for j in flight.waiting if j.group is not None and j.group == previous]
            fresh = [j for j in flight.waiting if j.group not in busy]
            job = (same or fresh or flight.waiting)[0]
        pool = self._open()
        channel = self._dask_progress  # a pool worker has its own since its start
        try:
            future = pool.submit(
                call_relaying_warnings, _call, job.fn, job.args, self.execution.job_threads, channel
            )
        except BrokenProcessPool:
            # a worker died after the last wait: this job never ran, it stays queued
            if self.execution.executor != "process":
                raise
            return False
        if flight.suspects:
            flight.suspects.pop(0)
            flight.alone.add(job.key)
        else:
            flight.waiting.remove(job)
        flight.running[future] = job
        if on_start is not None:
            on_start(job)
        return True

    def _fill(
        self, flight: _Flight, previous: list[str | None], on_start: Callable[[Job], None] | None
    ) -> bool:
        """Up to the window; the next jobs of the groups of those just finished."""
        while (flight.suspects or flight.waiting) and len(flight.running) < self._window(flight):
            if not self._submit(flight, previous.pop(0) if previous else None, on_start):
                return False
        return True

    def _settle(self, flight: _Flight, job: Job, future: futures.Future[Any]) -> Finished | None:
        """A finished job's outcome; ``None`` if its worker died and it runs again."""
        try:
            value = relay(future.result(), self.shown)
        except BrokenProcessPool:
            if self.execution.executor != "process":
                raise
            if job.key in flight.alone:
                flight.alone.discard(job.key)
                return Finished(job, died=WORKER_DIED)
            flight.suspects.append(job)
            return None
        except Exception as error:
            if not killed_dask_worker(error):
                raise
            # Dask retried the job on other workers itself; the cluster is fine
            return Finished(job, died=f"{DASK_WORKER_DIED}: {error}")
        flight.alone.discard(job.key)
        return Finished(job, value)

    def _run_pooled(
        self, todo: list[Job], on_start: Callable[[Job], None] | None
    ) -> Iterator[Finished]:
        flight = _Flight(waiting=todo)
        broken = not self._fill(flight, [], on_start)
        while flight.running or broken:
            if broken:
                # the pool is gone, and every other job in flight with it
                futures.wait(list(flight.running))
                for future, job in flight.running.items():
                    outcome = self._settle(flight, job, future)
                    if outcome is not None:
                        yield outcome
                flight.running.clear()
                self._renew()
                broken = not self._fill(flight, [], on_start)
                continue
            done, _ = futures.wait(
                list(flight.running), timeout=0.2, return_when=futures.FIRST_COMPLETED
            )
            self._drain()
            previous: list[str | None] = []
            for future in done:
                job = flight.running.pop(future)
                outcome = self._settle(flight, job, future)
                if outcome is None:
                    broken = True
                    continue
                previous.append(job.group)
                yield outcome
            if not broken:
                broken = not self._fill(flight, previous, on_start)
