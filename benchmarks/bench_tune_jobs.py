"""Wall time of ``spot-bench tune --strategy sherlock``: the frame cache, and --jobs 2.

Run:  .venv/bin/python benchmarks/bench_tune_jobs.py [--budget 24] [--repeats 3]

Spot's [space] (14,400 configurations) on one synthetic-viso sequence (512 px, 40
frames), sherlock with its defaults, seed 1. Three ways, each the whole command in
a fresh process, alternated, median of the repeats:

- ``--jobs 1`` with the frame cache off (``SPOT_FRAMEWORK_FRAME_CACHE_MB=0``: every
  configuration renders the 40 frames again, as before the cache);
- ``--jobs 1`` as shipped (frames rendered once, replayed); the same 24
  configurations as the first line, so the two times compare directly;
- ``--jobs 2``: two proposals per step (the default ``--batch``) on a pool of two.
  Its configurations differ from the one-at-a-time run's, and cost differs a lot
  between configurations, so this line gives seconds per sample and the
  hypervolume of precision and recall reached (one sequence: an illustration; the
  sample cost of batching is measured by benchmarks/bench_dse.py --batch).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DATASET = "synthetic-viso:frames=40,size=512,seed=4"


def tune(jobs: int, budget: int, cache: bool) -> tuple[float, float]:
    out = tempfile.mkdtemp(prefix="bench-tune-")
    argv = [
        str(Path(sys.executable).with_name("spot-bench")),
        "tune",
        "--method",
        "spot",
        "--datasets",
        DATASET,
        "--strategy",
        "sherlock",
        "--budget",
        str(budget),
        "--jobs",
        str(jobs),
        "--seed",
        "1",
        "--out",
        out,
        "--json",
    ]
    env = dict(os.environ)
    if not cache:
        env["SPOT_FRAMEWORK_FRAME_CACHE_MB"] = "0"
    start = time.perf_counter()
    text = subprocess.run(argv, check=True, capture_output=True, text=True, env=env).stdout
    seconds = time.perf_counter() - start
    shutil.rmtree(out)
    (entry,) = json.loads(text)["sequences"].values()
    return seconds, float(entry["hypervolume"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=24)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    ways = {"jobs 1, no cache": (1, False), "jobs 1": (1, True), "jobs 2 (batch 2)": (2, True)}
    runs: dict[str, list[tuple[float, float]]] = {name: [] for name in ways}
    for _ in range(args.repeats):
        for name, (jobs, cache) in ways.items():
            runs[name].append(tune(jobs, args.budget, cache))
    print(f"sherlock, spot, {args.budget} samples on {DATASET}, median of {args.repeats}")
    print("| way | seconds | seconds per sample | hypervolume |")
    print("| --- | --- | --- | --- |")
    for name, values in runs.items():
        seconds = statistics.median(s for s, _ in values)
        print(f"| {name} | {seconds:.1f} | {seconds / args.budget:.2f} | {values[0][1]:.4f} |")


if __name__ == "__main__":
    main()
