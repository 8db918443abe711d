"""The runner's costs: overhead over the bare pipeline, --jobs 2 scaling, --record cost.

Run:  .venv/bin/python benchmarks/bench_runner.py

1. Overhead: one cell (spot on synthetic-viso, 512 px, 150 frames), run (a) as a bare
   ``Pipeline.run`` loop over the frames and (b) through ``runner.run_cells`` in
   process (scoring, MOT metrics, HOTA, track file, result file). Alternated, median
   of 3 each. Frame rendering is inside both.
2. Throughput: 4 cells with ``--jobs 1`` (in-process; OpenCV on every core, and
   again with ``--threads 1``) and ``--jobs 2`` (process pool, one thread per job).
3. Recording: the same cell with and without ``--record``: extra seconds and bytes per
   frame.
"""

from __future__ import annotations

import shutil
import statistics
import tempfile
import time
from pathlib import Path

from spot_framework import runner
from spot_framework.allocator import reuse_freed_memory
from spot_framework.datasets import open_dataset
from spot_framework.methods import load_method
from spot_framework.pipeline import Pipeline

SPEC = "synthetic-viso:frames=150,size=512,seed=2"


def bare(method_name: str) -> float:
    (sequence,) = open_dataset(SPEC).sequences()
    pipeline = Pipeline(load_method(method_name))
    start = time.perf_counter()
    for _ in pipeline.run(sequence.frames()):
        pass
    return time.perf_counter() - start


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
    resolved = [(m, load_method(m)) for m in (methods or [method_name])]
    cells = runner.plan_cells(
        resolved,
        datasets,
        out=out,
        protocol="final",
        max_size=None,
        mot_threshold=1e-7,
        record=record,
    )
    start = time.perf_counter()
    runner.run_cells(cells, executor="process" if jobs > 1 else "local", jobs=jobs, threads=threads)
    return time.perf_counter() - start, out


def main() -> None:
    reuse_freed_memory()  # as the command line does
    a, b = [], []
    for _ in range(3):
        a.append(bare("spot"))
        seconds, out = through_runner("spot", [SPEC])
        b.append(seconds)
        shutil.rmtree(out)
    direct, ran = statistics.median(a), statistics.median(b)
    print(
        f"| overhead | bare pipeline {direct:.2f} s | runner {ran:.2f} s | "
        f"+{(ran / direct - 1) * 100:.1f} % |"
    )

    four = [f"synthetic-viso:frames=60,size=512,seed={s}" for s in (1, 2)]
    methods = ["spot", "spot:background.s=40"]
    # --jobs 1 as shipped lets OpenCV use every core; with --threads 1 it is one core,
    # which isolates the pool's own scaling. Alternated, median of 3 each.
    timings: dict[str, list[float]] = {"one": [], "one_single": [], "two": []}
    for _ in range(3):
        for name, jobs, threads in (("one", 1, None), ("one_single", 1, 1), ("two", 2, None)):
            seconds, out = through_runner("spot", four, methods=methods, jobs=jobs, threads=threads)
            timings[name].append(seconds)
            shutil.rmtree(out)
    one, single, two = (statistics.median(timings[k]) for k in ("one", "one_single", "two"))
    print(
        f"| throughput, 4 cells | --jobs 1 {one:.2f} s (--threads 1: {single:.2f} s) | "
        f"--jobs 2 {two:.2f} s | {one / two:.2f}x ({single / two:.2f}x against one thread) |"
    )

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
    main()
