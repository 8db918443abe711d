"""Shared-work grid against one-by-one runs on Spot's Table 3.1 space.

Run:  .venv/bin/python benchmarks/bench_grid.py [--size 512] [--frames 120] [--plain 4]
      [--groups 1] [--spread] [--jobs 1] [--no-unstepped] [--profile FILE]

Subset: the 160 downstream configurations (eps x m x ko) of one upstream group
(kp, h, s), the shape of the whole space (90 such groups); ``--groups N``: those of
the first N groups, in one tree, as a tune scores batches of up to 512. The shared
grid evaluates them all in one pass over the frames; the plain pipeline runs ``--plain`` of them one
by one (each through ``run_cell``, scoring included) in the same process. Reported:
seconds per configuration and configurations per second for both, and their ratio.
The scores of the plain runs are checked against the grid's. The grid also runs once
with the stages' steps ignored (each stage one node, as before steps existed), so the
gain of sharing inside a stage is measured beside the rest; its scores are asserted
equal. ``--profile FILE`` writes a cProfile of the grid with steps.
"""

from __future__ import annotations

import argparse
import cProfile
import resource
import time
from concurrent import futures
from unittest import mock

import numpy as np

from spot_framework._pool import worker_context
from spot_framework.bench import run_cell
from spot_framework.datasets import open_dataset
from spot_framework.methods import load_method, space_grid
from spot_framework.tuning import grid as grid_module
from spot_framework.tuning.grid import evaluate_shared


def _latin_hypercube(keys: list[tuple], count: int, seed: int = 0) -> list[tuple]:
    """``count`` groups such that each knob's values are taken in equal shares (a
    Latin hypercube, each knob's order shuffled), the nearest existing group each."""
    rng = np.random.default_rng(seed)
    values = [sorted({key[i] for key in keys}) for i in range(len(keys[0]))]
    picks = []
    for knob in values:
        shares = [knob[int(j * len(knob) / count)] for j in range(count)]
        picks.append([shares[i] for i in rng.permutation(count)])
    chosen = []
    for j in range(count):
        wanted = tuple(p[j] for p in picks)
        if wanted in keys and wanted not in chosen:
            chosen.append(wanted)
    return chosen


def _score_tree(spec: str, tree: list[dict]) -> list:
    import cv2

    cv2.setNumThreads(1)  # the processes share the cores, as a tune's do
    (sequence,) = open_dataset(spec).sequences()
    return evaluate_shared(load_method("spot").with_space("thesis"), tree, sequence)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--plain", type=int, default=4)
    parser.add_argument(
        "--groups", type=int, default=1, help="whole (kp, h, s) groups scored in one tree"
    )
    parser.add_argument(
        "--spread",
        action="store_true",
        help="the groups evenly spaced over the space (a stratified sample), one tree each",
    )
    parser.add_argument(
        "--no-unstepped", action="store_true", help="skip the grid with the steps ignored"
    )
    parser.add_argument(
        "--jobs", type=int, default=1, help="score the groups on this many processes (wall time)"
    )
    parser.add_argument("--profile", help="write a cProfile of the grid (with steps) here")
    args = parser.parse_args()
    method = load_method("spot").with_space("thesis")  # Table 3.1
    everything = space_grid(method)
    upstream = ("preprocessor.kp", "background.h", "background.s")
    keys = list(dict.fromkeys(tuple(c[k] for k in upstream) for c in everything))
    if args.spread:  # a Latin hypercube over kp, h and s: each knob's values in proportion
        chosen = _latin_hypercube(keys, args.groups)
        trees = [[c for c in everything if tuple(c[k] for k in upstream) == key] for key in chosen]
    else:  # the first groups in the grid's own order, in one tree
        first = set(keys[: args.groups])
        chosen = keys[: args.groups]
        trees = [[c for c in everything if tuple(c[k] for k in upstream) in first]]
    group = [c for tree in trees for c in tree]
    (sequence,) = open_dataset(
        f"synthetic-viso:frames={args.frames},size={args.size},seed=1"
    ).sequences()
    profile = cProfile.Profile() if args.profile else None
    start = time.perf_counter()
    if profile:
        profile.enable()
    if args.jobs > 1:  # one group per job, each process rendering the frames itself
        spec = f"synthetic-viso:frames={args.frames},size={args.size},seed=1"
        with futures.ProcessPoolExecutor(args.jobs, mp_context=worker_context()) as pool:
            parts = list(pool.map(_score_tree, [spec] * len(trees), trees))
        shared = [counts for part in parts for counts in part]
    else:
        shared = [counts for tree in trees for counts in evaluate_shared(method, tree, sequence)]
    if profile:
        profile.disable()
        profile.dump_stats(args.profile)
    shared_seconds = (time.perf_counter() - start) / len(group)
    whole_seconds = None
    if not args.no_unstepped:
        start = time.perf_counter()
        with mock.patch.object(grid_module, "stage_steps", lambda cls: ()):
            whole = [c for tree in trees for c in evaluate_shared(method, tree, sequence)]
        whole_seconds = (time.perf_counter() - start) / len(group)
        assert [(c.tp, c.fp, c.fn) for c in whole] == [(c.tp, c.fp, c.fn) for c in shared]
    step = max(1, len(group) // args.plain)
    picked = list(range(0, len(group), step))[: args.plain]
    start = time.perf_counter()
    for index in picked:
        result = run_cell(method.with_overrides(group[index]), sequence, dataset="bench")
        counts = shared[index]
        assert (result.scores["tp"], result.scores["fp"], result.scores["fn"]) == (
            counts.tp,
            counts.fp,
            counts.fn,
        )
    plain_seconds = (time.perf_counter() - start) / len(picked)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"space {len(everything)} configurations; subset {len(group)} "
        f"({len(chosen)} whole kp, h, s group(s): {', '.join(map(str, chosen))}); "
        f"{args.size}x{args.size}, {args.frames} frames; peak RSS {peak_mb:.0f} MB"
    )
    print("| way | s per configuration | configurations per s |")
    print("| --- | --- | --- |")
    print(f"| shared grid | {shared_seconds:.3f} | {1 / shared_seconds:.2f} |")
    if whole_seconds is not None:
        print(f"| shared grid, steps ignored | {whole_seconds:.3f} | {1 / whole_seconds:.2f} |")
    print(
        f"| plain pipeline ({len(picked)} configs) | {plain_seconds:.2f} | "
        f"{1 / plain_seconds:.3f} |"
    )
    unstepped = (
        f" ({plain_seconds / whole_seconds:.1f}x with the steps ignored)" if whole_seconds else ""
    )
    print(
        f"speed-up per configuration: {plain_seconds / shared_seconds:.1f}x{unstepped}; "
        "scores identical"
    )
    hours = shared_seconds * len(everything) / 3600
    ways = f"{args.jobs} processes" if args.jobs > 1 else "one process"
    print(f"the whole space at this rate ({ways}, wall time): {hours:.2f} h")


if __name__ == "__main__":
    main()
