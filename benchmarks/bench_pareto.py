"""The three-objective Pareto mask: the sweep against the pairwise filter it replaced.

Run:  .venv/bin/python benchmarks/bench_pareto.py [--points 14400] [--seed 0]

Both on the same points, in this process: uniform random points (a small front), and
points whose second objective trades off against the first (a large front), as on a
method's space when the explorer filters its predictions. Prints each one's seconds,
whether the masks agree, and the ratio.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from spot_framework.tuning.pareto import pareto_mask, pareto_mask_pairwise


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=14_400)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    uniform = rng.random((args.points, 3))
    trade_off = np.c_[uniform[:, 0], 1 - uniform[:, 0] + 0.01 * uniform[:, 1], uniform[:, 2]]
    print("| points | front | pairwise s | sweep s | same mask | ratio |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, points in (("uniform", uniform), ("trade-off", trade_off)):
        start = time.perf_counter()
        reference = pareto_mask_pairwise(points)
        slow = time.perf_counter() - start
        start = time.perf_counter()
        mask = pareto_mask(points, ["min"] * 3)
        fast = time.perf_counter() - start
        same = bool(np.array_equal(mask, reference))
        print(
            f"| {name} ({len(points)}) | {int(mask.sum())} | {slow:.3f} | {fast:.3f} | "
            f"{same} | {slow / fast:.0f}x |"
        )


if __name__ == "__main__":
    main()
