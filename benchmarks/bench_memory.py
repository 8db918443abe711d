"""Peak memory while iterating a long sequence (and running Spot over it) stays flat.

Run:  .venv/bin/python benchmarks/bench_memory.py [--size 1024] [--lengths 100,1000]
      [--method spot]

For each length, a fresh process-local measurement with tracemalloc (numpy and
OpenCV allocations through Python are traced) reports the peak traced memory while
iterating ``synthetic-viso`` frames; with ``--method`` the method also runs on them.
Flat means: the peak at 1000 frames is within a few percent of the peak at 100.
"""

from __future__ import annotations

import argparse
import resource
import tracemalloc

from spot_framework import load_method
from spot_framework.datasets import open_dataset
from spot_framework.pipeline import Pipeline


def peak(size: int, frames: int, method: str | None) -> float:
    (sequence,) = open_dataset(f"synthetic-viso:frames={frames},size={size},seed=1").sequences()
    pipeline = Pipeline(load_method(method)) if method else None
    tracemalloc.start()
    for frame in sequence.frames():
        if pipeline is not None:
            pipeline.process(frame)
    _, top = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return top / 2**20


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--lengths", default="100,1000")
    parser.add_argument("--method", default=None)
    args = parser.parse_args()
    print(f"| frames | {args.size}x{args.size}, method | peak traced MiB |")
    print("| --- | --- | --- |")
    for length in (int(v) for v in args.lengths.split(",")):
        mib = peak(args.size, length, args.method)
        print(f"| {length} | {args.method or 'iterate only'} | {mib:.1f} |", flush=True)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"max RSS of the whole process: {rss:.0f} MiB")


if __name__ == "__main__":
    main()
