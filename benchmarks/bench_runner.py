"""The runner's costs: overhead over the bare pipeline, --jobs 2 scaling, --record cost.

Run:  .venv/bin/python benchmarks/bench_runner.py

1. Overhead: one cell (spot on synthetic-viso, 512 px, 150 frames), run (a) as a bare
   ``Pipeline.run`` loop over the frames (timed from opening the sequence, which
   both need) and (b) through ``runner.run_cells`` in process (the same, plus ground
   truth, scoring, MOT metrics, HOTA, track file, result file). Alternated, median
   of 3 each. Frame rendering is inside both.
2. Throughput: 4 cells with ``--jobs 1`` (in-process; OpenCV on every core, and
   again with ``--threads 1``) and ``--jobs 2`` (process pool, one thread per job).
   Each run is a fresh process, timed from where ``spot-bench run`` starts its work
   (so the pool's start-up counts), and again as the whole command.
   ``--throughput [FRAMES]`` runs only this part, on sequences of FRAMES frames
   (60 by default; start-up weighs less in longer cells). It also prints the ceiling that two cores
   put on the ratio: ``--jobs 1`` already keeps more than one core busy (OpenCV's
   threads; CPU seconds over wall seconds of its ``run_cells``), and two one-thread
   workers can at best halve the one-thread run's CPU seconds.
3. Recording: the same cell with and without ``--record``: extra seconds and bytes per
   frame.

``--overhead [ROUNDS]`` runs part 1 alone (5 rounds by default), with each round's
pair. ``--corun`` instead: how much slower one cell's pipeline runs when another copy runs
beside it (fresh processes, one OpenCV thread, 3 passes over 60 frames read into
memory first, so that nothing but the pipeline is timed; alone, then two at once,
twice; also each stage's seconds). Two workers can gain at most 2x over one thread divided
by this.
"""

from __future__ import annotations

import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING or __name__ != "__main__" or sys.argv[1:2] not in (["--child"], ["--corun-child"]):
    # a --child run imports the framework inside its clock, as the command does
    from spot_framework import runner
    from spot_framework.datasets import open_dataset
    from spot_framework.methods import load_method
    from spot_framework.pipeline import Pipeline

SPEC = "synthetic-viso:frames=150,size=512,seed=2"


def bare(method_name: str) -> float:
    """The pipeline called directly: open the sequence, build the stages, run."""
    method = load_method(method_name)
    start = time.perf_counter()
    (sequence,) = open_dataset(SPEC).sequences()
    pipeline = Pipeline(method)
    for _ in pipeline.run(sequence.frames()):
        pass
    return time.perf_counter() - start


def _plan(methods: list[str], datasets: list[str], out: Path, *, record: bool) -> list[Any]:
    """The cells ``spot-bench run`` would plan (final protocol, default thresholds)."""
    from spot_framework import runner as run_module  # imported here: a --child's clock
    from spot_framework.methods import load_method as load
    from spot_framework.scoring.settings import Scoring

    return run_module.plan_cells(
        [(m, load(m)) for m in methods],
        datasets,
        out=out,
        scoring=Scoring(),
        outputs=run_module.Outputs(record=record),
    )


def through_runner(
    method_name: str,
    datasets: list[str],
    *,
    jobs: int = 1,
    record: bool = False,
    methods: list[str] | None = None,
    threads: int | None = None,
) -> tuple[float, Path]:
    out = Path(tempfile.mkdtemp(prefix="bench-runner-"))
    cells = _plan(methods or [method_name], datasets, out, record=record)
    start = time.perf_counter()
    from spot_framework.jobs import Execution

    runner.run_cells(cells, execution=Execution.from_cli(None, jobs, threads))
    return time.perf_counter() - start, out


def four(frames: int = 60) -> list[str]:
    """The throughput runs' two sequences (each with both methods: 4 cells)."""
    return [f"synthetic-viso:frames={frames},size=512,seed={s}" for s in (1, 2)]


FOUR = four()
FOUR_METHODS = ["spot", "spot:background.s=40"]


def child(jobs: int, threads: int | None, frames: int = 60) -> None:
    """One throughput run in a fresh process, timed as ``spot-bench run`` does its work.

    The clock starts where the command's ``run`` starts: the fork server is started
    (with --jobs 2), the framework imported, the methods loaded, the cells planned
    and run. Nothing was imported before, so every run pays its own start-up.
    """
    start = time.perf_counter()
    from spot_framework._pool import start_workers_early

    start_workers_early(None, jobs)
    from spot_framework import runner as run_module
    from spot_framework.jobs import Execution

    out = Path(tempfile.mkdtemp(prefix="bench-runner-"))
    cells = _plan(FOUR_METHODS, four(frames), out, record=False)
    planned = time.perf_counter()
    cpu = time.process_time()  # this process, all its threads (not the pool's workers)
    run_module.run_cells(cells, execution=Execution.from_cli(None, jobs, threads))
    end = time.perf_counter()
    cpu = time.process_time() - cpu
    shutil.rmtree(out)
    print(f"{end - start:.4f} {end - planned:.4f} {cpu:.4f}")


def corun_child() -> None:
    """One cell's pipeline, one thread, on frames already in memory: CPU and wall s."""
    import resource

    import cv2

    cv2.setNumThreads(1)
    from spot_framework.datasets import open_dataset
    from spot_framework.methods import load_method
    from spot_framework.pipeline import Pipeline

    (sequence,) = open_dataset(FOUR[0]).sequences()
    frames = list(sequence.frames())
    method = load_method("spot")
    stages: dict[str, float] = {}
    before = resource.getrusage(resource.RUSAGE_SELF)
    start = time.perf_counter()
    for _ in range(3):
        for result in Pipeline(method).run(iter(frames)):
            for stage, seconds in result.seconds.items():
                stages[stage] = stages.get(stage, 0.0) + seconds
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_SELF)
    print(
        f"{wall:.3f} {after.ru_utime - before.ru_utime:.3f} "
        f"{after.ru_stime - before.ru_stime:.3f} {after.ru_minflt - before.ru_minflt} "
        + " ".join(f"{stage}={seconds:.3f}" for stage, seconds in stages.items())
    )


def _corun_line(text: str) -> tuple[tuple[float, ...], dict[str, float]]:
    """A --corun-child's line: (wall, user, system, faults) and seconds per stage."""
    wall, user, system, faults, *stages = text.split()
    per_stage = {k: float(v) for k, v in (item.split("=") for item in stages)}
    return (float(wall), float(user), float(system), float(faults)), per_stage


def corun() -> None:
    argv = [sys.executable, __file__, "--corun-child"]
    alone, paired = [], []
    for _ in range(2):
        alone.append(subprocess.run(argv, check=True, capture_output=True, text=True).stdout)
        pair = [subprocess.Popen(argv, stdout=subprocess.PIPE, text=True) for _ in range(2)]
        paired += [process.communicate()[0] for process in pair]
    parsed = {"alone": [_corun_line(t) for t in alone], "paired": [_corun_line(t) for t in paired]}
    for name, runs in parsed.items():
        for (wall, user, system, faults), stages in runs:
            print(
                f"| {name} | {wall:.3f} s | user {user:.3f} s | system {system:.3f} s | "
                f"{faults:.0f} faults | "
                + ", ".join(f"{stage} {seconds:.3f}" for stage, seconds in stages.items())
                + " |"
            )
    for stage in parsed["alone"][0][1]:
        each = {k: statistics.median(r[1][stage] for r in v) for k, v in parsed.items()}
        print(
            f"{stage}: {each['alone']:.3f} s alone, {each['paired']:.3f} s side by side, "
            f"{each['paired'] / max(each['alone'], 1e-9):.2f}x"
        )
    walls = {k: statistics.median(r[0][0] for r in v) for k, v in parsed.items()}
    print(f"side by side / alone: {walls['paired'] / walls['alone']:.2f}x")


def _child_run(jobs: int, threads: int | None, frames: int = 60) -> tuple[float, float, float]:
    """Seconds from the start of run, of run_cells alone, and CPU seconds of run_cells."""
    argv = [sys.executable, __file__, "--child", str(jobs), str(threads or 0), str(frames)]
    text = subprocess.run(argv, check=True, capture_output=True, text=True).stdout
    total, cells, cpu = (float(v) for v in text.split())
    return total, cells, cpu


def _command_run(jobs: int, frames: int = 60) -> float:
    """The whole ``spot-bench run`` command: interpreter start, report and plots too."""
    out = tempfile.mkdtemp(prefix="bench-runner-")
    argv = [
        str(Path(sys.executable).with_name("spot-bench")),
        "run",
        "--methods",
        ",".join(FOUR_METHODS),
        "--datasets",
        ",".join(four(frames)),
        "--out",
        out,
        "--jobs",
        str(jobs),
        "--json",
    ]
    start = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True)
    seconds = time.perf_counter() - start
    shutil.rmtree(out)
    return seconds


def throughput(frames: int = 60) -> None:
    """4 cells, --jobs 1 against --jobs 2; each run a fresh process, alternated, median of 3.

    --jobs 1 as shipped lets OpenCV use every core; with --threads 1 it is one core,
    which isolates the pool's own scaling. ``frames``: each sequence's length.
    """
    print(f"4 cells of {frames} frames (512 px)")
    runs: dict[str, list[tuple[float, float, float]]] = {"one": [], "one_single": [], "two": []}
    commands: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(3):
        for name, jobs, threads in (("one", 1, None), ("one_single", 1, 1), ("two", 2, None)):
            runs[name].append(_child_run(jobs, threads, frames))
        for jobs in (1, 2):
            commands[jobs].append(_command_run(jobs, frames))
    total = {k: statistics.median(t for t, _, _ in v) for k, v in runs.items()}
    cells = {k: statistics.median(c for _, c, _ in v) for k, v in runs.items()}
    # --jobs 1 already runs on more than one core (OpenCV's threads): the cores it
    # keeps busy, CPU seconds over wall seconds, bound what two workers can gain
    busy = statistics.median(cpu / c for _, c, cpu in runs["one"])
    work = statistics.median(cpu for _, _, cpu in runs["one_single"])
    print(
        f"| throughput, 4 cells, from the start of run | --jobs 1 {total['one']:.2f} s "
        f"(--threads 1: {total['one_single']:.2f} s) | --jobs 2 {total['two']:.2f} s | "
        f"{total['one'] / total['two']:.2f}x "
        f"({total['one_single'] / total['two']:.2f}x against one thread) |"
    )
    print(
        f"| throughput, run_cells alone | --jobs 1 {cells['one']:.2f} s "
        f"(--threads 1: {cells['one_single']:.2f} s) | --jobs 2 {cells['two']:.2f} s | "
        f"{cells['one'] / cells['two']:.2f}x |"
    )
    print(
        f"| ceiling of --jobs 2 over --jobs 1 on two cores, run_cells | --jobs 1 keeps "
        f"{busy:.2f} cores busy | one-thread work {work:.2f} CPU s, so --jobs 2 >= "
        f"{work / 2:.2f} s | {2 / busy:.2f}x (by cores), {cells['one'] / (work / 2):.2f}x "
        f"(by work) |"
    )
    one, two = statistics.median(commands[1]), statistics.median(commands[2])
    print(
        f"| whole command (interpreter, report, plots) | --jobs 1 {one:.2f} s | "
        f"--jobs 2 {two:.2f} s | {one / two:.2f}x |"
    )


def overhead(rounds: int = 3) -> None:
    """The bare pipeline and the runner on the same cell, alternated; medians and pairs.

    One round of each first, not counted: the runner's first cell imports the scorers
    (scipy.optimize, motmetrics and pandas), once per process.
    """
    bare("spot")
    shutil.rmtree(through_runner("spot", [SPEC])[1])
    a, b = [], []
    for _ in range(rounds):
        a.append(bare("spot"))
        seconds, out = through_runner("spot", [SPEC])
        b.append(seconds)
        shutil.rmtree(out)
    direct, ran = statistics.median(a), statistics.median(b)
    pairs = ", ".join(f"{(y / x - 1) * 100:+.1f}" for x, y in zip(a, b, strict=True))
    print(
        f"| overhead | bare pipeline {direct:.2f} s | runner {ran:.2f} s | "
        f"{(ran / direct - 1) * 100:+.1f} % (each round: {pairs} %) |"
    )


def main() -> None:
    overhead()

    throughput()

    plain, out3 = through_runner("spot", [SPEC])
    recorded, out4 = through_runner("spot", [SPEC], record=True)
    size = sum(p.stat().st_size for p in (out4 / "record").rglob("*.mcap"))
    frames = 150
    print(
        f"| --record | +{(recorded - plain) / frames * 1e3:.1f} ms per frame | "
        f"{size / frames / 1024:.0f} KiB per frame (512x512 PNG frames and masks) | |"
    )
    shutil.rmtree(out3)
    shutil.rmtree(out4)


if __name__ == "__main__":
    if sys.argv[1:2] == ["--child"]:
        child(int(sys.argv[2]), int(sys.argv[3]) or None, *map(int, sys.argv[4:5]))
    elif sys.argv[1:2] == ["--throughput"]:
        throughput(*map(int, sys.argv[2:3]))
    elif sys.argv[1:2] == ["--overhead"]:
        overhead(int(sys.argv[2]) if len(sys.argv) > 2 else 5)
    elif sys.argv[1:2] == ["--corun"]:
        corun()
    elif sys.argv[1:2] == ["--corun-child"]:
        corun_child()
    else:
        main()
