"""spot-bench run: resumable cells, failures isolated, executors agree, recordings read back."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import types
import warnings
from concurrent import futures
from pathlib import Path
from typing import ClassVar

import cv2
import numpy as np
import pytest

from spot_framework import hookimpl, jobs, report, results, runner
from spot_framework.cli import main
from spot_framework.files import slug
from spot_framework.jobs import Execution
from spot_framework.methods import load_method
from spot_framework.registry import build_catalogue, use_catalogue
from spot_framework.scoring.settings import Scoring
from spot_framework.stages import EmptyConfig
from spot_framework.types import Foreground

SQUARES = "synthetic-squares:frames=20,size=64,squares=2,contrast=30"
STABLE = (
    "method",
    "dataset",
    "sequence",
    "frames",
    "tp",
    "fp",
    "fn",
    "precision",
    "recall",
    "f1",
    "mota",
    "idf1",
    "idsw",
    "hota",
    "status",
)


def plan(tmp_path, methods=("fd", "fd:background.threshold=20"), datasets=(SQUARES,), **kw):
    resolved = [(m, load_method(m)) for m in methods]
    return runner.plan_cells(
        resolved, list(datasets), out=tmp_path, scoring=Scoring(), outputs=runner.Outputs(**kw)
    )


def cli(*args: str) -> list[str]:
    """The command line of ``spot-bench ARGS`` in a child process."""
    return [sys.executable, "-m", "spot_framework.cli", *args]


def stable(rows):
    return sorted(tuple(r[k] for k in STABLE) for r in rows)


def test_a_run_reads_each_sequence_once_and_forgets_it_after(tmp_path, monkeypatch):
    from spot_framework.datasets.synthetic import SquaresSequence

    renders = []
    real = SquaresSequence.render
    monkeypatch.setattr(
        SquaresSequence, "render", lambda self, i: renders.append(i) or real(self, i)
    )
    other = "synthetic-squares:frames=20,size=64,squares=2,contrast=30,seed=4"
    cells = plan(
        tmp_path / "a",
        methods=("fd", "fd:background.threshold=20", "mog2"),
        datasets=(SQUARES, other),
    )
    rows = runner.run_cells(cells)
    assert len(renders) == 2 * 20  # 6 cells, 2 sequences, each rendered once
    from spot_framework.datasets import cache

    assert cache._PROCESS == []  # nothing kept for a later run
    fresh = [
        runner.execute_cell(c)
        for c in plan(
            tmp_path / "b",
            methods=("fd", "fd:background.threshold=20", "mog2"),
            datasets=(SQUARES, other),
        )
    ]
    assert stable(rows) == stable(fresh)  # reading every cell afresh gives the same rows
    assert len(renders) == 2 * 20 + 6 * 20


def test_a_bad_frame_cache_budget_is_a_usage_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SPOT_FRAMEWORK_FRAME_CACHE_MB", "lots")
    with pytest.raises(SystemExit) as stop:
        main(["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(tmp_path)])
    assert stop.value.code == 2
    assert "SPOT_FRAMEWORK_FRAME_CACHE_MB='lots'" in capsys.readouterr().err
    assert not list((tmp_path / "cells").glob("*.json"))  # no cell ran


def test_a_pool_worker_takes_the_next_cell_on_its_sequence(tmp_path, monkeypatch):
    import threading
    from concurrent import futures

    ran: list[tuple[str, str]] = []

    def fake(cell):
        time.sleep(0.02 if cell.sequence_key.endswith("squares-0") else 0.5)
        ran.append((threading.current_thread().name, cell.sequence))
        return {"key": cell.key, "method": cell.label}

    monkeypatch.setattr(runner, "_guarded", fake)
    threads = futures.ThreadPoolExecutor(2)
    monkeypatch.setattr(
        jobs, "make_pool", lambda name, count, channel=None: (threads, threads.shutdown)
    )
    other = "synthetic-squares:frames=20,size=64,squares=2,contrast=30,seed=4"
    cells = plan(tmp_path, datasets=(SQUARES, other))  # a1 a2 b1 b2
    assert [c.sequence for c in cells] == ["squares-0", "squares-0", "squares-4", "squares-4"]
    started: list[str] = []
    events = runner.RunEvents(on_cell_start=lambda cell: started.append(cell.sequence))
    rows = runner.run_cells(cells, execution=Execution("process", 2), events=events)
    assert len(rows) == 4
    assert started[:2] == ["squares-0", "squares-4"]  # one per sequence to start with
    first, second = ran[0], ran[1]
    # the worker that finished the short squares-0 cell took the other squares-0 cell
    assert first[1] == second[1] == "squares-0" and first[0] == second[0]
    assert {seq for _, seq in ran[2:]} == {"squares-4"}


def test_rerun_skips_every_cell(tmp_path):
    cells = plan(tmp_path)
    first = runner.run_cells(cells)
    seen = []
    events = runner.RunEvents(on_cell_done=lambda cell, row, skipped: seen.append(skipped))
    second = runner.run_cells(plan(tmp_path), events=events)
    assert seen == [True, True]
    assert stable(first) == stable(second)
    forced = []
    events = runner.RunEvents(on_cell_done=lambda cell, row, skipped: forced.append(skipped))
    runner.run_cells(plan(tmp_path), force=True, events=events)
    assert forced == [False, False]


def test_a_rerun_asking_for_a_recording_runs_the_cells_that_have_none(tmp_path):
    first = runner.run_cells(plan(tmp_path))
    seen: list[bool] = []
    events = runner.RunEvents(on_cell_done=lambda cell, row, skipped: seen.append(skipped))
    recorded = plan(tmp_path, record=True)
    second = runner.run_cells(recorded, events=events)
    assert seen == [False, False]  # before: both skipped, and no recording written
    assert all(cell.record_path.is_file() for cell in recorded)
    assert stable(first) == stable(second)
    seen.clear()
    runner.run_cells(plan(tmp_path, record=True), events=events)
    assert seen == [True, True]  # recorded now: nothing to do


def test_cell_key_depends_on_the_resolved_spec(tmp_path):
    a, b = plan(tmp_path)
    assert a.key != b.key
    assert [c.key for c in plan(tmp_path)] == [a.key, b.key]


class Exploding:
    """A background stage that raises on frame 5."""

    name: ClassVar[str] = "test.exploding"
    kind: ClassVar[str] = "background"
    Config: ClassVar[type] = EmptyConfig

    def __init__(self, config):
        self.config = config
        self.count = 0

    def reset(self):
        self.count = 0

    def apply(self, image, motion):
        self.count += 1
        if self.count == 5:
            raise RuntimeError("boom on frame 5")
        return Foreground.from_mask(np.zeros(image.shape[:2], bool))


def test_a_plugin_raising_fails_its_cell_only(tmp_path):
    @hookimpl
    def spot_register_stages(registry):
        registry.add(Exploding)

    plugin = types.SimpleNamespace(spot_register_stages=spot_register_stages)
    catalogue = build_catalogue([("exploding", plugin)])
    with use_catalogue(catalogue):
        cells = plan(tmp_path, methods=("fd", "fd:background.use=test.exploding"))
        rows = runner.run_cells(cells)
    good, bad = rows
    assert good["status"] == "ok" and good["f1"] > 0.5
    assert bad["status"] == "failed" and "boom on frame 5" in bad["error"]
    assert bad["frames"] == 4
    # a failed cell is not finished: a rerun tries it again
    assert set(results.load_finished(tmp_path)) == {good["key"]}


CRASHING_PLUGIN = """
import os, signal
from typing import ClassVar
import cv2
import numpy as np
from spot_framework import hookimpl, jobs, report, runner
from spot_framework.stages import EmptyConfig
from spot_framework.types import Foreground


class Crash:
    name: ClassVar[str] = "crashtest.crash"
    kind: ClassVar[str] = "background"
    Config: ClassVar[type] = EmptyConfig

    def __init__(self, config):
        self.count = 0

    def reset(self):
        self.count = 0

    def apply(self, image, motion):
        self.count += 1
        if self.count == 3:  # as a segfault or the out-of-memory killer would
            # and at the worst moment: while this worker holds the lock of the queue
            # that carries every worker's progress to the parent
            if jobs._CHANNEL is not None:  # a process pool's worker
                jobs._CHANNEL._wlock.acquire()
            os.kill(os.getpid(), signal.SIGKILL)
        return Foreground.from_mask(np.zeros(image.shape[:2], bool))


@hookimpl
def spot_register_stages(registry):
    registry.add(Crash)
"""


@pytest.mark.slow
def test_a_worker_that_dies_fails_its_cell_only(tmp_path, plugin_environment, run_group):
    env = plugin_environment(tmp_path / "site", "crashtest", CRASHING_PLUGIN)
    methods = "fd,fd:background.use=crashtest.crash,fd:background.threshold=20"
    command = [sys.executable, "-m", "spot_framework.cli", "run", "--methods", methods]
    command += ["--datasets", SQUARES, "--out", str(tmp_path / "out"), "--jobs", "2", "--json"]
    # before: the pools that followed hung, their workers waiting at exit for the lock
    result = run_group(command, env=env, timeout=120)
    assert result.returncode == 1, result.stderr
    assert (tmp_path / "out" / "results.json").exists(), result.stderr
    rows = {
        r["method"]: r for r in json.loads((tmp_path / "out" / "results.json").read_text())["cells"]
    }
    assert set(rows) == {"fd", "fd:background.use=crashtest.crash", "fd:background.threshold=20"}
    dead = rows["fd:background.use=crashtest.crash"]
    assert dead["status"] == "failed" and "worker process running this cell died" in dead["error"]
    # the cells that shared the broken pool were run again and equal a run without it
    local = runner.run_cells(plan(tmp_path / "local"))
    assert stable([rows["fd"], rows["fd:background.threshold=20"]]) == stable(local)
    # the failed cell is not finished: a rerun tries it again, and only it
    again = run_group(command, env=env, timeout=120)
    assert again.returncode == 1, again.stderr
    assert set(results.load_finished(tmp_path / "out")) == {
        rows["fd"]["key"],
        rows["fd:background.threshold=20"]["key"],
    }


def test_a_pool_that_breaks_as_a_cell_is_submitted_takes_it_on_a_fresh_pool(
    tmp_path, monkeypatch, broken_on_submit
):
    methods = ("fd", "fd:background.threshold=20", "fd:background.threshold=30")
    pools = [broken_on_submit(2), jobs.InlineExecutor()]
    made: list[futures.Executor] = []

    def make_pool(name, count, channel=None):
        made.append(pools[len(made)])
        return made[-1], lambda: None

    monkeypatch.setattr(jobs, "make_pool", make_pool)
    started: list[str] = []
    events = runner.RunEvents(on_cell_start=lambda cell: started.append(cell.label))
    rows = runner.run_cells(
        plan(tmp_path, methods), execution=Execution("process", 2), events=events
    )
    assert len(made) == 2  # the broken pool was renewed once
    # the cell whose submission failed never ran there: it ran once, on the fresh pool
    assert started == list(methods)
    assert [r["status"] for r in rows] == ["ok"] * 3
    monkeypatch.undo()
    assert stable(rows) == stable(runner.run_cells(plan(tmp_path / "local", methods)))


@pytest.mark.slow
def test_killed_run_resumes_and_equals_an_uninterrupted_run(tmp_path):
    methods = "fd,fd:background.threshold=20,fd:background.threshold=30,fd:denoiser.kernel=3"
    data = "synthetic-squares:frames=150,size=160,squares=3"
    killed = tmp_path / "killed"

    def command_for(out):
        return [
            sys.executable,
            "-m",
            "spot_framework.cli",
            "run",
            "--methods",
            methods,
            "--datasets",
            data,
            "--out",
            str(out),
            "--json",
        ]

    command = command_for(killed)
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((killed / "cells").glob("*.json"))) < 1:
        time.sleep(0.05)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    finished = len(list((killed / "cells").glob("*.json")))
    assert 1 <= finished < 4, "the run was not interrupted mid-way"
    # killed: results.json, if it was written yet, holds the cells finished by then,
    # marked incomplete; report rebuilds it from cells/ and writes report.md
    if (killed / "results.json").exists():
        interim = json.loads((killed / "results.json").read_text())
        assert "incomplete" in interim["meta"] and len(interim["cells"]) <= finished
    main(["report", str(killed)])  # in this process: only the kill needs a child
    rebuilt = json.loads((killed / "results.json").read_text())["cells"]
    assert len(rebuilt) == finished and (killed / "report.md").is_file()
    main(command[3:])
    resumed = json.loads((killed / "results.json").read_text())["cells"]
    whole = tmp_path / "whole"
    main(command_for(whole)[3:])
    uninterrupted = json.loads((whole / "results.json").read_text())["cells"]
    assert len(resumed) == 4
    assert stable(resumed) == stable(uninterrupted)
    assert not list(killed.rglob("*.tmp"))


@pytest.mark.slow
@pytest.mark.parametrize("sent", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_is_an_interrupt_that_keeps_the_finished_cells(tmp_path, sent):
    out = tmp_path / "run"
    methods = "fd,fd:background.threshold=20,fd:background.threshold=30,fd:denoiser.kernel=3"
    data = "synthetic-squares:frames=150,size=160,squares=3"
    command = cli("run", "--methods", methods, "--datasets", data, "--out", str(out))
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "cells").glob("*.json"))) < 1:
        time.sleep(0.05)
    # what timeout and schedulers send; and what a closed terminal sends
    process.send_signal(sent)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 143, err
    cells = json.loads((out / "results.json").read_text())["cells"]
    assert 1 <= len(cells) < 4 and b"interrupted:" in err


@pytest.mark.slow
def test_process_pool_equals_local(tmp_path):
    local = runner.run_cells(plan(tmp_path / "a"))
    pooled = runner.run_cells(plan(tmp_path / "b"), execution=Execution("process", 2))
    assert stable(local) == stable(pooled)


@pytest.mark.parametrize(
    ("executor", "jobs", "starts"),
    [
        (None, 1, False),
        ("local", 4, False),
        (None, 2, True),
        ("process", 1, True),
        ("dask://127.0.0.1:1", 2, False),
    ],
)
def test_the_fork_server_starts_early_only_for_a_pool(monkeypatch, executor, jobs, starts):
    from multiprocessing import forkserver

    from spot_framework._pool import start_workers_early

    calls = []
    monkeypatch.setattr(forkserver, "ensure_running", lambda: calls.append(1))
    start_workers_early(executor, jobs)
    assert bool(calls) == starts


def test_a_pool_started_early_runs_the_cells(tmp_path):
    from multiprocessing import forkserver

    from spot_framework._pool import start_workers_early

    start_workers_early("process", 2)
    assert forkserver._forkserver._forkserver_pid is not None  # running, importing
    local = runner.run_cells(plan(tmp_path / "a"))
    pooled = runner.run_cells(plan(tmp_path / "b"), execution=Execution("process", 2))
    assert stable(local) == stable(pooled)


def test_a_failed_worker_warm_up_is_reported_and_does_not_raise(monkeypatch, capsys):
    # the fork server survives only an ImportError from its preload: anything else
    # raised there would kill it, and every pool would report broken workers
    import importlib

    from spot_framework import registry

    def broken() -> None:
        raise RuntimeError("discovery bug")

    monkeypatch.setattr(registry, "get_catalogue", broken)
    monkeypatch.delitem(sys.modules, "spot_framework._worker_preload", raising=False)
    importlib.import_module("spot_framework._worker_preload")
    error = capsys.readouterr().err
    assert "warming up the pool's workers failed (RuntimeError: discovery bug)" in error


def test_pool_workers_show_each_warning_once():
    # a grid's workers validate the same out-of-range value for every configuration
    pool, release = jobs.make_pool("process", 1)
    try:
        hook = pool.submit(eval, "__import__('warnings').showwarning.__module__").result()
    finally:
        release()
    assert hook == "spot_framework._warnings"


@pytest.mark.slow
def test_a_pool_runs_warnings_are_shown_once_by_the_command(
    tmp_path, plugin_environment, warning_plugin
):
    # each worker used to show them on its own stderr: once per worker, across the
    # progress display
    env = plugin_environment(tmp_path / "site", "warntest", warning_plugin)
    other = SQUARES.replace("contrast=30", "contrast=40")
    command = [sys.executable, "-m", "spot_framework.cli", "run"]
    command += ["--methods", "fd:background.use=warntest.warns", "--datasets", f"{SQUARES},{other}"]
    command += ["--jobs", "2", "--out", str(tmp_path / "out")]
    result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stderr.count("this stage warns on every frame") == 1, result.stderr
    assert "warning: RuntimeWarning: this stage warns on every frame" in result.stderr


@pytest.mark.slow
def test_a_dask_runs_warnings_are_shown_by_the_run_once(
    tmp_path, monkeypatch, plugin_environment, warning_plugin
):
    # a Dask worker used to write them to its log, where the user never saw them
    distributed = pytest.importorskip("distributed")
    site = tmp_path / "site"
    plugin_environment(site, "warntest", warning_plugin)
    monkeypatch.syspath_prepend(str(site))  # the workers' processes inherit the path
    datasets = (SQUARES, SQUARES.replace("contrast=30", "contrast=40"))
    with use_catalogue(build_catalogue()), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")  # once per place: what the run relays decides
        cells = plan(tmp_path / "out", ("fd:background.use=warntest.warns",), datasets=datasets)
        with distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster:
            rows = runner.run_cells(
                cells, execution=Execution(f"dask://{cluster.scheduler_address}")
            )
    assert len(rows) == 2 and all(row["status"] == "ok" for row in rows)
    relayed = [w for w in caught if "warns on every frame" in str(w.message)]
    assert len(relayed) == 1 and relayed[0].category is RuntimeWarning
    assert relayed[0].filename.endswith("warntest_plugin.py")


def test_pool_workers_report_every_frame(tmp_path):
    seen: dict[str, int] = {}

    def on_frame(key, done, total):
        assert 1 <= done <= total == 20
        seen[key] = max(seen.get(key, 0), done)

    cells = plan(tmp_path)
    runner.run_cells(
        cells, execution=Execution("process", 2), events=runner.RunEvents(on_frame=on_frame)
    )
    assert seen == {cell.key: 20 for cell in cells}


def test_threads_apply_to_the_cell_and_are_restored(tmp_path, monkeypatch):
    import cv2

    before = cv2.getNumThreads()
    during = []
    execute = runner._execute

    def spy(cell):
        during.append(cv2.getNumThreads())
        return execute(cell)

    monkeypatch.setattr(runner, "_execute", spy)
    runner.run_cells(plan(tmp_path, methods=("fd",)), execution=Execution(threads=1))
    assert during == [1]
    assert cv2.getNumThreads() == before


def test_dask_executor_equals_local(tmp_path):
    distributed = pytest.importorskip("distributed")
    local = runner.run_cells(plan(tmp_path / "a"))
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        remote = runner.run_cells(
            plan(tmp_path / "b"), execution=Execution(f"dask://{cluster.scheduler_address}")
        )
    assert stable(local) == stable(remote)


def test_dask_workers_report_frames(tmp_path):
    distributed = pytest.importorskip("distributed")
    seen: dict[str, int] = {}

    def on_frame(key, done, total):
        seen[key] = max(seen.get(key, 0), done)

    cells = plan(tmp_path)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        runner.run_cells(
            cells,
            execution=Execution(f"dask://{cluster.scheduler_address}"),
            events=runner.RunEvents(on_frame=on_frame),
        )
    assert seen == {cell.key: 20 for cell in cells}  # the last frame always arrives


@pytest.mark.slow
def test_a_run_stopped_by_a_bug_keeps_the_cells_that_finished(tmp_path, monkeypatch, capsys):
    real = runner.execute_cell
    calls: list[str] = []

    def second_cell_meets_a_bug(cell):
        calls.append(cell.label)
        if len(calls) == 2:  # outside any stage: not a failed cell, a bug in the run
            raise SystemError("a bug in the runner")
        return real(cell)

    monkeypatch.setattr(runner, "_guarded", second_cell_meets_a_bug)
    out = tmp_path / "run"
    methods = "fd,fd:background.threshold=20"
    with pytest.raises(SystemExit) as stopped:
        main(["run", "--methods", methods, "--datasets", SQUARES, "--out", str(out)])
    assert stopped.value.code == 1
    err = capsys.readouterr().err
    assert "SystemError: a bug in the runner" in err and "1 of 2 cells finished" in err
    (row,) = json.loads((out / "results.json").read_text())["cells"]
    assert row["method"] == "fd" and row["status"] == "ok"
    assert "fd" in (out / "report.md").read_text()
    # the rerun computes only the cell that did not finish
    rerun: list[str] = []
    monkeypatch.setattr(runner, "_guarded", lambda c: rerun.append(c.label) or real(c))
    main(["run", "--methods", methods, "--datasets", SQUARES, "--out", str(out), "--json"])
    assert rerun == ["fd:background.threshold=20"]
    printed = json.loads(capsys.readouterr().out)["cells"]
    assert {r["method"] for r in printed} == set(methods.split(","))


@pytest.mark.slow
def test_outputs_of_a_run(tmp_path, capsys):
    out = tmp_path / "run"
    main(
        [
            "run",
            "--methods",
            "fd",
            "--datasets",
            SQUARES,
            "--out",
            str(out),
            "--record",
            "--preview",
        ]
    )
    capsys.readouterr()
    document = json.loads((out / "results.json").read_text())
    (cell,) = document["cells"]
    for key in (
        "method",
        "dataset",
        "sequence",
        "frames",
        "precision",
        "recall",
        "f1",
        "tp",
        "fp",
        "fn",
        "mota",
        "motp",
        "idf1",
        "idsw",
        "hota",
        "seconds",
        "fps",
        "status",
    ):
        assert key in cell
    assert document["aggregates"][0]["level"] == "dataset"
    assert document["aggregates"][0]["sequence"] is None
    lines = (out / "results.csv").read_text().splitlines()
    header = lines[0]
    assert header.startswith("level,method,dataset,sequence,frames,precision,recall,f1")
    assert [line.split(",")[0] for line in lines[1:]] == ["sequence", "dataset"]
    assert header.endswith(",status,protocol,max_size,mot_threshold,error")
    assert (out / "config" / "fd.toml").is_file()
    assert load_method(out / "config" / "fd.toml").digest() == load_method("fd").digest()
    report = (out / "report.md").read_text()
    assert "protocol" in report.lower() and "plots/f1.png" in report
    assert (out / "plots" / "f1.png").stat().st_size > 1000
    tracks = (out / cell["tracks"]).read_text().splitlines()
    assert tracks and len(tracks[0].split(",")) == 10
    assert list((out / "preview").rglob("*.mp4"))
    about = check_recording(next((out / "record").rglob("*.mcap")), out / cell["tracks"])
    assert about["method"] == "fd" and about["dataset"] == SQUARES
    assert about["sequence"] == cell["sequence"] and about["version"]
    assert load_method_from_toml(about["config"]).digest() == load_method("fd").digest()
    assert json.loads((out / "record" / "foxglove-layout.json").read_text())["layout"]
    # PNG on request, for frames that must stay lossless
    lossless = tmp_path / "png"
    main(["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(lossless),
          "--record", "--record-format", "png"])  # fmt: skip
    (png,) = (lossless / "record").rglob("*.mcap")
    (jpeg,) = (out / "record").rglob("*.mcap")
    check_recording(png, out / cell["tracks"], image_format="png")
    assert jpeg.stat().st_size < png.stat().st_size


@pytest.mark.slow
def test_a_resume_records_again_in_another_format_or_quality(tmp_path):
    out = tmp_path / "run"
    again = ["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(out), "--record"]
    main([*again, "--record-format", "png"])
    (recording,) = (out / "record").rglob("*.mcap")
    (tracks,) = (out / "tracks").rglob("*.txt")
    written = recording.stat().st_mtime_ns
    main([*again, "--record-format", "png"])  # the same format: kept
    assert recording.stat().st_mtime_ns == written
    main(again)  # JPEG now: recorded again
    check_recording(recording, tracks, image_format="jpeg")
    written = recording.stat().st_mtime_ns
    main([*again, "--record-quality", "50"])
    assert recording.stat().st_mtime_ns != written


def load_method_from_toml(text: str):
    import tomllib

    from spot_framework.methods import parse_method, resolve

    return resolve(parse_method(tomllib.loads(text)))


def check_recording(path: Path, tracks: Path, image_format: str = "jpeg") -> dict[str, str]:
    """Decode every message with Foxglove's schemas; returns the file's metadata record."""
    from mcap.decoder import DecoderFactory as BaseFactory
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    class JsonFactory(BaseFactory):
        def decoder_for(self, message_encoding, schema):
            return (lambda data: json.loads(data)) if message_encoding == "json" else None

    from spot_framework.recording import START_NS

    per_frame: dict[int, int] = {}
    errors: dict[int, dict[str, int]] = {}
    metrics: dict[int, dict[str, int]] = {}
    colours: dict[str, set[tuple[float, ...]]] = {}
    names = {}
    with open(path, "rb") as handle:
        reader = make_reader(handle, decoder_factories=[DecoderFactory(), JsonFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            names[channel.topic] = schema.name
            # a fixed start (2000-01-01), then the sequence's 10 fps
            frame = round((message.log_time - START_NS) / 1e8)
            assert message.log_time >= START_NS
            if channel.topic == "/tracks":
                per_frame[frame] = len(decoded.points)
                assert len(decoded.texts) == len(decoded.points)
                for point, text in zip(decoded.points, decoded.texts, strict=True):
                    c = point.outline_color
                    colours.setdefault(text.text, set()).add((c.r, c.g, c.b))
            if channel.topic == "/errors":
                labels = [text.text for text in decoded.texts]
                errors[frame] = {k: labels.count(k) for k in ("false positive", "missed")}
            if channel.topic == "/metrics" and "tp" in decoded:
                metrics[frame] = {"false positive": decoded["fp"], "missed": decoded["fn"]}
            if channel.topic == "/image":
                magic = {"png": b"\x89PNG", "jpeg": b"\xff\xd8\xff"}[image_format]
                assert decoded.format == image_format and decoded.data[:3] == magic[:3]
                assert cv2.imdecode(np.frombuffer(decoded.data, np.uint8), 0) is not None
            if channel.topic == "/foreground":  # masks stay lossless
                assert decoded.format == "png" and decoded.data[:4] == b"\x89PNG"
        (metadata,) = list(reader.iter_metadata())
    assert names["/image"] == names["/foreground"] == "foxglove.CompressedImage"
    for topic in ("/detections", "/tracks", "/ground_truth"):
        assert names[topic] == "foxglove.ImageAnnotations"
    assert names["/metrics"] == "spot.FrameMetrics"
    counted: dict[int, int] = {}
    for line in tracks.read_text().splitlines():
        frame = int(line.split(",")[0]) - 1
        counted[frame] = counted.get(frame, 0) + 1
    assert {f: n for f, n in per_frame.items() if n} == counted
    # /errors marks exactly the boxes the scoring counted against the method, frame by frame
    assert errors and errors == metrics
    assert all(len(seen) == 1 for seen in colours.values())  # one colour per track id...
    if len(colours) > 1:  # ...and not one colour for all
        assert len(set.union(*colours.values())) > 1
    assert metadata.name == "spot-framework"
    return dict(metadata.metadata)


@pytest.mark.slow
def test_report_merges_runs_without_recomputing(tmp_path, capsys):
    a, b, merged = tmp_path / "a", tmp_path / "b", tmp_path / "merged"
    main(["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(a)])
    main(
        [
            "run",
            "--methods",
            "fd:background.threshold=25",
            "--datasets",
            "synthetic-squares:frames=20,size=64,squares=2,contrast=30,seed=4",
            "--out",
            str(b),
        ]
    )
    capsys.readouterr()
    before = {p: p.stat().st_mtime_ns for p in (a / "cells").glob("*.json")}
    main(["report", str(a), str(b), "--out", str(merged)])
    text = (merged / "report.md").read_text()
    assert "Merged from" in text
    assert "fd:background.threshold=25" in text and "| fd |" in text
    assert "overall rank" in text and "protocol" in text.lower()
    assert {p: p.stat().st_mtime_ns for p in (a / "cells").glob("*.json")} == before


@pytest.mark.slow
def test_a_merged_report_keeps_runs_scored_differently_apart(tmp_path, capsys):
    final, loose, merged = tmp_path / "final", tmp_path / "loose", tmp_path / "merged"
    main(["run", "--methods", "fd,mog2", "--datasets", SQUARES, "--out", str(final)])
    main(["run", "-m", "fd", "-d", SQUARES, "--protocol", "problem1", "--out", str(loose)])
    capsys.readouterr()
    main(["report", str(final), str(loose), "--out", str(merged)])
    text = (merged / "report.md").read_text()
    # before: fd's cells of both protocols pooled into one aggregate, ranked together
    any_overlap = ", MOT any overlap"
    assert f"{SQUARES} [final, no size limit{any_overlap}]" in text
    assert f"{SQUARES} [problem1{any_overlap}]" in text
    assert "scored in more than one way" in text
    one_way = (final / "report.md").read_text()  # one run: its datasets keep their names
    assert "[final]" not in one_way and "more than one way" not in one_way
    cells = report.merge_runs([report.load_run(final), report.load_run(loose)])
    aggregates = results.aggregate(cells)
    assert len([a for a in aggregates if a["method"] == "fd"]) == 2
    loose_fd = next(a for a in aggregates if a["protocol"] == "problem1")
    loose_cell = json.loads((loose / "results.json").read_text())["cells"][0]
    assert (loose_fd["tp"], loose_fd["fp"]) == (loose_cell["tp"], loose_cell["fp"])


def test_plot_labels_tell_apart_sequences_of_one_name():
    assert report._told_apart("viso:/d [problem1]", "001") == "001 [problem1]"
    assert report._told_apart("synthetic-viso:seed=2", "viso-000") == (
        "viso-000 (synthetic-viso:seed=2)"
    )


def test_methods_with_equal_mean_ranks_share_their_overall_place():
    rows = [
        {"method": "a", "dataset": "x", "f1": 0.9},
        {"method": "b", "dataset": "y", "f1": 0.2},  # alone on its dataset: rank 1 too
        {"method": "c", "dataset": "x", "f1": 0.5},
    ]
    ranks = report.rank(rows)
    assert [ranks[m]["overall"] for m in "abc"] == [1, 1, 3]


def test_a_viso_run_reports_the_published_figures_beside_ours(tmp_path, capsys):
    data, out = tmp_path / "viso-seq", tmp_path / "run"
    main(["dataset", "make", "viso:frames=8,size=96,seed=2", "--out", str(data)])
    main(["run", "--methods", "fd", "--datasets", f"viso:{data}", "--out", str(out)])
    capsys.readouterr()
    report = (out / "report.md").read_text()
    assert "Published VISO figures" in report
    assert "thesis final objective" in report and "Yin et al." in report


@pytest.mark.slow
def test_plotting_preloads_in_a_thread_with_the_file_backend(fresh_python):
    # a pool run imports matplotlib while it waits for the cells; the report then
    # finds it loaded, with the non-interactive backend it needs
    code = (
        "import sys; from spot_framework.report import preload_plotting; "
        "assert 'matplotlib' not in sys.modules; preload_plotting().join(); "
        "import matplotlib; "
        "print('matplotlib.pyplot' in sys.modules, matplotlib.get_backend().lower())"
    )
    assert fresh_python(code).split() == ["True", "agg"]


@pytest.mark.slow
def test_a_cell_that_kills_its_dask_workers_fails_alone(tmp_path, monkeypatch, plugin_environment):
    distributed = pytest.importorskip("distributed")
    import dask

    site = tmp_path / "site"
    plugin_environment(site, "crashtest", CRASHING_PLUGIN)
    monkeypatch.syspath_prepend(str(site))  # the workers' processes inherit the path
    methods = ("fd", "fd:background.use=crashtest.crash", "fd:background.threshold=20")
    with (
        use_catalogue(build_catalogue()),
        dask.config.set(
            {"distributed.scheduler.allowed-failures": 1}  # retried once, on a fresh worker
        ),
    ):
        cells = plan(tmp_path / "out", methods)
        with distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster:
            rows = runner.run_cells(
                cells, execution=Execution(f"dask://{cluster.scheduler_address}")
            )
    by_method = {r["method"]: r for r in rows}
    dead = by_method["fd:background.use=crashtest.crash"]
    assert dead["status"] == "failed" and "worker" in dead["error"]
    local = runner.run_cells(plan(tmp_path / "local"))
    assert stable([by_method["fd"], by_method["fd:background.threshold=20"]]) == stable(local)


def _strict(text: str):
    """Parse JSON as JavaScript's JSON.parse or jq would: NaN and Infinity are errors."""

    def refuse(constant):
        raise ValueError(f"not JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


def _images(folder: Path, count: int = 6) -> Path:
    import cv2

    folder.mkdir(parents=True)
    for index in range(count):
        frame = np.full((48, 48), 90, np.uint8)
        frame[10:16, 4 + 3 * index : 10 + 3 * index] = 200
        cv2.imwrite(str(folder / f"{index:04d}.png"), frame)
    return folder


def test_cells_without_ground_truth_or_result_have_no_score(tmp_path, capsys):
    @hookimpl
    def spot_register_stages(registry):
        registry.add(Exploding)

    plugin = types.SimpleNamespace(spot_register_stages=spot_register_stages)
    unlabelled = f"images:{_images(tmp_path / 'frames')}"
    out = tmp_path / "run"
    with (
        use_catalogue(build_catalogue([("exploding", plugin)])),
        pytest.raises(SystemExit) as exit_,
    ):
        main(
            [
                "run",
                "--methods",
                "fd,fd:background.use=test.exploding",
                "--datasets",
                f"{SQUARES},{unlabelled}",
                "--out",
                str(out),
            ]
        )
    assert exit_.value.code == 1  # two cells failed
    printed = capsys.readouterr().out
    document = _strict((out / "results.json").read_text())
    cells = {(c["method"], c["dataset"]): c for c in document["cells"]}
    broken = "fd:background.use=test.exploding"
    for key in ((broken, SQUARES), ("fd", unlabelled), (broken, unlabelled)):
        for score in ("precision", "recall", "f1", "tp", "mota", "idf1", "hota"):
            assert cells[key][score] is None, (key, score)
    assert cells[("fd", SQUARES)]["f1"] > 0.5
    lines = {(a["method"], a["dataset"]): a for a in document["aggregates"]}
    # the dataset line of fd on squares is its one scored cell; the broken one has none
    assert lines[("fd", SQUARES)]["f1"] == cells[("fd", SQUARES)]["f1"]
    assert lines[(broken, SQUARES)]["f1"] is None
    assert lines[(broken, SQUARES)]["left_out"] == {"failed": 1}
    assert lines[("fd", unlabelled)]["left_out"] == {"no ground truth": 1}
    ranks = report.rank(document["aggregates"])
    assert ranks["fd"] == {SQUARES: 1, "overall": 1} and broken not in ranks
    text = (out / "report.md").read_text()
    assert "2 failed, 1 no ground truth" in text
    row = next(line for line in text.splitlines() if line.startswith(f"| {broken} |"))
    assert "0.000" not in row and row.endswith("| - |")  # no score, no rank
    # the printed table: "-" (no 0.000, no star) in every score column of such a line
    table_lines = [line.split("│") for line in printed.splitlines() if "images:" in line]
    assert len(table_lines) == 2
    for fields in table_lines:  # method, dataset, P, R, F1, MOTA, IDF1, HOTA, fps, status
        assert [f.strip() for f in fields[3:9]] == ["-"] * 6


def test_every_json_the_run_writes_is_strict(tmp_path, capsys):
    # no detection at all: MOTA is defined (-0 FP, all missed) but MOTP has no match
    out = tmp_path / "run"
    main(["run", "--methods", "fd:background.threshold=254", "--datasets", SQUARES,
          "--out", str(out), "--json"])  # fmt: skip
    printed = _strict(capsys.readouterr().out)
    document = _strict((out / "results.json").read_text())
    (cell,) = document["cells"]
    assert cell["motp"] is None and cell["motp_iou"] is None and cell["tp"] == 0
    assert printed == document  # --json prints results.json itself
    for path in (out / "cells").glob("*.json"):
        _strict(path.read_text())


@pytest.mark.slow
def test_fps_keep_the_conditions_they_were_measured_under(tmp_path, capsys):
    out = tmp_path / "run"
    main(["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(out)])
    capsys.readouterr()
    main(["run", "--methods", "fd,fd:background.threshold=20", "--datasets", SQUARES,
          "--out", str(out), "--jobs", "2"])  # fmt: skip
    printed = capsys.readouterr().out
    document = json.loads((out / "results.json").read_text())
    meta = document["meta"]["timing"]
    assert meta["jobs"] == 2 and meta["executor"] == "process" and meta["threads"] == 1
    assert meta["cpus"] == os.cpu_count() and meta["cpu"]
    first, second = document["cells"]  # the first cell was kept from the one-job run
    assert first["timing"]["jobs"] == 1 and first["timing"]["executor"] == "local"
    assert second["timing"]["jobs"] == 2 and second["timing"]["threads"] == 1
    text = (out / "report.md").read_text()
    assert "fps measured under different conditions" in text
    assert "[A] local, 1 job" in text and "[B] process, 2 jobs, 1 OpenCV threads each" in text
    # not ranked against each other: no "best" star in the fps column
    fps_cells = [line.split("│")[-3] for line in printed.splitlines() if "synthetic" in line]
    assert fps_cells and not any("*" in cell for cell in fps_cells)


DETERMINISM = "synthetic-viso:frames=16,size=96"
COUNTED = ("tp", "fp", "fn", "mot_fp", "mot_fn", "idsw", "frag", "idf1", "hota")


@pytest.mark.slow
def test_a_cells_counts_depend_only_on_its_method_config_and_sequence(tmp_path):
    from spot_framework.registry import get_catalogue

    names = sorted(get_catalogue().methods)
    assert {"spot", "fd", "mog2", "knn", "vibe", "knn+reg"} <= set(names)
    # each method alone, in plan order, in this process
    first = runner.run_cells(plan(tmp_path / "a", methods=names, datasets=(DETERMINISM,)))
    # again, in reverse order, each after a knn of another config (OpenCV's global
    # random generator: KNN drew on it), in this process and on a pool of two
    noise = "knn:background.dist2_threshold=100"
    interleaved = [m for name in reversed(names) for m in (noise, name)]
    local = runner.run_cells(plan(tmp_path / "b", methods=interleaved, datasets=(DETERMINISM,)))
    pooled = runner.run_cells(
        plan(tmp_path / "c", methods=interleaved, datasets=(DETERMINISM,)),
        execution=Execution("process", 2),
    )
    for rows in (local, pooled):
        again = {r["method"]: r for r in rows if r["method"] != noise}
        for row in first:
            assert row["status"] == "ok", row["method"]
            theirs = again[row["method"]]
            assert [row[k] for k in COUNTED] == [theirs[k] for k in COUNTED], row["method"]


def test_output_names_are_unique_per_label(tmp_path):
    long = "fd:background.threshold=20"
    shared = "fd:background.threshold=20," + "denoiser.kernel=3," * 4
    first, second = shared + "regions.min_area=2", shared + "regions.min_area=3"
    assert first[:80] == second[:80]
    names = {slug(x) for x in (first, second, "fd:a_b", "fd_a_b", "fd:a b", long)}
    assert len(names) == 6
    assert slug("fd") == "fd" and slug("mog2+reg") == "mog2+reg"
    cells = plan(tmp_path, methods=(first, second))
    for attribute in ("tracks_path", "record_path", "preview_path"):
        assert len({getattr(c, attribute) for c in cells}) == 2


def test_a_configuration_given_twice_runs_once_and_keeps_each_label(tmp_path, monkeypatch):
    ran: list[str] = []
    real = runner.execute_cell
    monkeypatch.setattr(runner, "_guarded", lambda c: ran.append(c.label) or real(c))
    # fd twice, and an alias of fd (its default threshold spelt out)
    default = load_method("fd").stage("background").config.threshold
    alias = f"fd:background.threshold={default}"
    with pytest.warns(UserWarning) as caught:
        cells = plan(tmp_path, methods=("fd", "fd", alias))
    messages = " ".join(str(w.message) for w in caught)
    assert "'fd' is given twice: run once" in messages
    assert f"{alias!r} is the same configuration as 'fd'" in messages
    rows = runner.run_cells(cells)
    assert ran == ["fd"]  # computed once
    assert [r["method"] for r in rows] == ["fd", alias]
    assert rows[0]["tp"] == rows[1]["tp"] and rows[0]["key"] == rows[1]["key"]


@pytest.mark.slow
def test_a_second_run_on_the_same_out_is_refused_and_the_first_completes(tmp_path):
    out = tmp_path / "run"
    data = "synthetic-squares:frames=120,size=160,squares=3"
    command = cli("run", "--methods", "fd,fd:background.threshold=20", "--datasets", data,
                  "--out", str(out), "--record")  # fmt: skip
    first = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 60
    while time.time() < deadline and not (out / ".lock").is_file():
        time.sleep(0.02)
    while time.time() < deadline and "pid" not in (out / ".lock").read_text():
        time.sleep(0.02)
    second = subprocess.run(command, capture_output=True, text=True)
    _, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    assert second.returncode == 2
    assert f"in use by another spot-bench command (pid {first.pid}" in second.stderr
    cells = json.loads((out / "results.json").read_text())["cells"]
    assert [c["status"] for c in cells] == ["ok", "ok"]
    for cell in plan(out, methods=("fd", "fd:background.threshold=20"), record=True,
                     datasets=("synthetic-squares:frames=120,size=160,squares=3",)):  # fmt: skip
        assert cell.outputs_complete
    assert not list(out.rglob("*.part"))


@pytest.mark.slow
def test_a_resume_reruns_cells_whose_outputs_are_missing_or_damaged(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "--methods", "fd,fd:background.threshold=20", "--datasets", SQUARES,
            "--out", str(out), "--record", "--json"]  # fmt: skip
    main(args)
    first = {c["method"]: c for c in json.loads(capsys.readouterr().out)["cells"]}
    (out / first["fd"]["tracks"]).unlink()  # a deleted tracks file
    cells = plan(out, methods=("fd", "fd:background.threshold=20"), record=True)
    damaged = cells[1].record_path
    damaged.write_bytes(damaged.read_bytes()[: damaged.stat().st_size // 2])  # a cut MCAP
    assert not cells[0].outputs_complete and not cells[1].outputs_complete
    main(args)
    again = {c["method"]: c for c in json.loads(capsys.readouterr().out)["cells"]}
    assert all(cell.outputs_complete for cell in cells)
    assert stable(again.values()) == stable(first.values())


def test_frames_are_kept_only_for_a_sequence_another_cell_replays(tmp_path, monkeypatch):
    asked: list[tuple[str, bool]] = []
    real = runner.sequence_for

    def recording(dataset, name, *, reuse):
        asked.append((dataset, reuse))
        return real(dataset, name, reuse=reuse)

    monkeypatch.setattr(runner, "sequence_for", recording)
    other = "synthetic-squares:frames=20,size=64,squares=2,contrast=30,seed=4"
    runner.run_cells(plan(tmp_path / "a", methods=("fd",), datasets=(SQUARES, other)))
    assert asked == [(SQUARES, False), (other, False)]  # one cell each: nothing kept
    asked.clear()
    runner.run_cells(plan(tmp_path / "b", methods=("fd", "mog2"), datasets=(SQUARES,)))
    assert asked == [(SQUARES, True), (SQUARES, True)]


@pytest.mark.slow
def test_every_registered_method_resumes_after_sigkill_as_if_never_stopped(tmp_path):
    from spot_framework.registry import get_catalogue

    methods = ",".join(sorted(get_catalogue().methods))
    data = "synthetic-viso:frames=24,size=96"

    def command_for(out):
        return cli("run", "--methods", methods, "--datasets", data, "--out", str(out), "--json")

    killed = tmp_path / "killed"
    process = subprocess.Popen(
        command_for(killed), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.time() + 120
    while time.time() < deadline and len(list((killed / "cells").glob("*.json"))) < 3:
        time.sleep(0.02)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    total = len(methods.split(","))
    assert 3 <= len(list((killed / "cells").glob("*.json"))) < total, "not stopped mid-way"
    main(command_for(killed)[3:])  # in this process: only the kill needs a child
    whole = tmp_path / "whole"
    main(command_for(whole)[3:])
    resumed = json.loads((killed / "results.json").read_text())["cells"]
    uninterrupted = json.loads((whole / "results.json").read_text())["cells"]
    assert len(resumed) == total
    assert stable(resumed) == stable(uninterrupted)


def test_the_shipped_foxglove_layout_shows_the_recorded_topics():
    from spot_framework.recording import foxglove_layout

    layout = json.loads(foxglove_layout().read_text())
    recorded = {"/image", "/foreground", "/detections", "/tracks", "/ground_truth", "/errors"}
    images = [c["imageMode"] for k, c in layout["configById"].items() if k.startswith("Image!")]
    assert {image["imageTopic"] for image in images} == {"/image", "/foreground"}
    assert set().union(*(image["annotations"] for image in images)) <= recorded
    plots = [c for k, c in layout["configById"].items() if k.startswith("Plot!")]
    assert {p["value"] for p in plots[0]["paths"]} == {"/metrics.tp", "/metrics.fp", "/metrics.fn"}

    def panels(node):
        return [node] if isinstance(node, str) else panels(node["first"]) + panels(node["second"])

    assert sorted(panels(layout["layout"])) == sorted(layout["configById"])
