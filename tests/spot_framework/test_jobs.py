"""The one job executor of run, tune and study."""

from __future__ import annotations

import warnings

import cv2
import pytest

from spot_framework import jobs
from spot_framework.errors import UsageError
from spot_framework.jobs import Execution, Job, JobExecutor

KILL_SELF = "__import__('os').kill(__import__('os').getpid(), 9)"
WARN = "__import__('warnings').warn('a warning from a worker', RuntimeWarning)"
THREADS = "__import__('cv2').getNumThreads()"


def expression_jobs(*expressions: str) -> list[Job]:
    # eval is importable by any worker: no test module has to be
    return [Job(str(i), eval, (text,), group=None) for i, text in enumerate(expressions)]


def test_execution_from_the_command_line():
    assert Execution.from_cli(None, 1) == Execution("local", 1)
    assert Execution.from_cli(None, 3) == Execution("process", 3)
    assert Execution.from_cli("dask://host:8786", 2).dask
    assert Execution("local").job_threads is None  # all cores in this process
    assert Execution("process", 2).job_threads == 1  # the jobs share the cores
    assert Execution("process", 2, threads=2).job_threads == 2
    with pytest.raises(UsageError, match="unknown executor 'threads'"):
        Execution("threads")


def test_in_process_jobs_run_in_order_with_their_threads_restored():
    before = cv2.getNumThreads()
    with JobExecutor(Execution("local", threads=1)) as executor:
        done = list(executor.run(expression_jobs("1 + 1", THREADS)))
    assert [d.value for d in done] == [2, 1]
    assert cv2.getNumThreads() == before


def test_a_jobs_error_reaches_the_caller():
    with JobExecutor(Execution("local")) as executor, pytest.raises(ZeroDivisionError):
        list(executor.run(expression_jobs("1 / 0")))


@pytest.mark.slow
def test_progress_reaches_the_caller_from_a_pool():
    seen: list[tuple[str, int, int]] = []
    report = "__import__('spot_framework.jobs').jobs.report_progress('a', 3, 4)"
    with JobExecutor(Execution("process", 1), on_frame=lambda *item: seen.append(item)) as pool:
        list(pool.run(expression_jobs(report)))
    assert seen == [("a", 3, 4)]


@pytest.mark.slow
def test_a_worker_killed_mid_batch_fails_its_job_only():
    work = expression_jobs("1", KILL_SELF, "2", "3", THREADS)
    started: list[str] = []
    with JobExecutor(Execution("process", 2)) as pool:
        done = {d.job.key: d for d in pool.run(work, on_start=lambda j: started.append(j.key))}
    assert done["1"].died == jobs.WORKER_DIED and done["1"].value is None
    assert {k: d.value for k, d in done.items() if k != "1"} == {"0": 1, "2": 2, "3": 3, "4": 1}
    assert all(d.died is None for k, d in done.items() if k != "1")
    # the jobs in flight with it ran again (alone), the others once
    assert started.count("1") == 2 and sorted(set(started)) == ["0", "1", "2", "3", "4"]


def test_the_workers_warnings_are_shown_here_once():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        with JobExecutor(Execution("process", 2)) as pool:
            values = [d.value for d in pool.run(expression_jobs(WARN, WARN, WARN))]
    assert values == [None, None, None]
    relayed = [w for w in caught if "a warning from a worker" in str(w.message)]
    assert len(relayed) == 1 and relayed[0].category is RuntimeWarning


@pytest.mark.slow
def test_a_job_that_kills_its_dask_workers_is_reported_died():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        execution = Execution(f"dask://{cluster.scheduler_address}", 2)
        with JobExecutor(execution) as pool:
            done = {d.job.key: d for d in pool.run(expression_jobs("40 + 2", KILL_SELF))}
    assert done["0"].value == 42 and done["0"].died is None
    assert done["1"].died is not None and done["1"].died.startswith(jobs.DASK_WORKER_DIED)


def test_opencv_threads_are_restored_after_a_study(tmp_path):
    from spot_framework.methods import load_method
    from spot_framework.tuning.settings import StudySettings
    from spot_framework.tuning.study import run_study

    before = cv2.getNumThreads()
    cv2.setNumThreads(2)
    try:
        run_study(
            [load_method("fd")],
            ["synthetic-squares:frames=12,size=48,squares=1,contrast=30"],
            out=tmp_path / "study",
            design=StudySettings(budget=2, strategy="random"),
        )
        assert cv2.getNumThreads() == 2  # a local study used to leave it at 1
    finally:
        cv2.setNumThreads(before)


def test_a_pool_whose_shutdown_hangs_has_its_workers_killed(monkeypatch):
    import concurrent.futures

    pool = concurrent.futures.ProcessPoolExecutor(max_workers=1)
    assert pool.submit(int, "7").result() == 7
    (worker,) = list(pool._processes.values())
    real = pool.shutdown
    monkeypatch.setattr(
        pool, "shutdown", lambda wait=True, cancel_futures=False: worker.join()
    )  # a shutdown that waits for a worker that never leaves
    monkeypatch.setattr(jobs, "POOL_SHUTDOWN_WAIT", 0.5)
    jobs._release_process_pool(pool)
    assert not worker.is_alive()
    real(wait=True)


def test_releasing_a_dask_pool_cancels_its_jobs_instead_of_waiting(monkeypatch):
    # Ctrl-C with a Dask executor used to wait for every submitted cell (12.7 s for 4
    # cells of 150 frames at 512 px on one remote worker; 2.1 s now, by hand)
    distributed = pytest.importorskip("distributed")
    calls = []

    class Executor:
        def shutdown(self, wait=True):
            calls.append(("shutdown", wait))

    class Client:
        def __init__(self, address):
            calls.append(("client", address))

        def get_executor(self):
            return Executor()

        def close(self):
            calls.append(("close",))

    monkeypatch.setattr(distributed, "Client", Client)
    _, release = jobs.make_pool("dask://host:8786", 2)
    release()
    assert calls == [("client", "host:8786"), ("shutdown", False), ("close",)]
