"""Shared-work grid against one-by-one runs on Spot's Table 3.1 space.

Run:  .venv/bin/python benchmarks/bench_grid.py [--size 512] [--frames 120] [--plain 4]
      [--groups 1] [--profile FILE]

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
import time
from unittest import mock

from spot_framework.bench import run_cell
from spot_framework.datasets import open_dataset
from spot_framework.methods import load_method, space_grid
from spot_framework.tuning import grid as grid_module
from spot_framework.tuning.grid import evaluate_shared


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--plain", type=int, default=4)
    parser.add_argument(
        "--groups", type=int, default=1, help="whole (kp, h, s) groups scored in one tree"
    )
    parser.add_argument("--profile", help="write a cProfile of the grid (with steps) here")
    args = parser.parse_args()
    method = load_method("spot")
    everything = space_grid(method)
    upstream = ("preprocessor.kp", "background.h", "background.s")
    keys = list(dict.fromkeys(tuple(c[k] for k in upstream) for c in everything))
    chosen = set(keys[: args.groups])  # the first groups in the grid's own order
    group = [c for c in everything if tuple(c[k] for k in upstream) in chosen]
    (sequence,) = open_dataset(
        f"synthetic-viso:frames={args.frames},size={args.size},seed=1"
    ).sequences()
    profile = cProfile.Profile() if args.profile else None
    start = time.perf_counter()
    if profile:
        profile.enable()
    shared = evaluate_shared(method, group, sequence)
    if profile:
        profile.disable()
        profile.dump_stats(args.profile)
    shared_seconds = (time.perf_counter() - start) / len(group)
    start = time.perf_counter()
    with mock.patch.object(grid_module, "stage_steps", lambda cls: ()):
        whole = evaluate_shared(method, group, sequence)
    whole_seconds = (time.perf_counter() - start) / len(group)
    assert [(c.tp, c.fp, c.fn) for c in whole] == [(c.tp, c.fp, c.fn) for c in shared]
    step = max(1, len(group) // args.plain)
    picked = list(range(0, len(group), step))[: args.plain]
    start = time.perf_counter()
    for index in picked:
        result = run_cell(method.with_overrides(group[index]), sequence, dataset="bench")
        counts = shared[index]
        assert (result.tp, result.fp, result.fn) == (counts.tp, counts.fp, counts.fn)
    plain_seconds = (time.perf_counter() - start) / len(picked)
    print(
        f"space {len(everything)} configurations; subset {len(group)} "
        f"({args.groups} whole kp, h, s group(s)); "
        f"{args.size}x{args.size}, {args.frames} frames"
    )
    print("| way | s per configuration | configurations per s |")
    print("| --- | --- | --- |")
    print(f"| shared grid | {shared_seconds:.3f} | {1 / shared_seconds:.2f} |")
    print(f"| shared grid, steps ignored | {whole_seconds:.3f} | {1 / whole_seconds:.2f} |")
    print(
        f"| plain pipeline ({len(picked)} configs) | {plain_seconds:.2f} | "
        f"{1 / plain_seconds:.3f} |"
    )
    print(
        f"speed-up per configuration: {plain_seconds / shared_seconds:.1f}x "
        f"({plain_seconds / whole_seconds:.1f}x with the steps ignored; scores identical)"
    )


if __name__ == "__main__":
    main()
