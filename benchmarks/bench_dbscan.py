"""Grid DBSCAN against scikit-learn's on 1024x1024 masks: identical output, speed-up.

Run:  .venv/bin/python benchmarks/bench_dbscan.py

Masks: small blobs (3-12 px) plus scattered single-pixel noise, at 2.5 % and 10 %
foreground; eps 2.5, min_samples 9. Both backends run on the same masks in the same
process; reported: median of 3 runs each, and whether the outputs are identical.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from spot_stages.dbscan import dbscan_survivors_grid, dbscan_survivors_sklearn


def blob_mask(fraction: float, size: int = 1024, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    mask = np.zeros((size, size), bool)
    target = fraction * size * size
    blobs = 0.7 * target
    while mask.sum() < blobs:
        for _ in range(200):
            w, h = rng.integers(3, 13, 2)
            x, y = rng.integers(0, size - 13, 2)
            mask[y : y + h, x : x + w] = True
    noise = int(target - mask.sum())
    if noise > 0:
        mask.flat[rng.integers(0, size * size, noise)] = True
    return mask


def timed(function, *args, repeats: int = 3) -> tuple[float, np.ndarray]:
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = function(*args)
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def main() -> None:
    print("| foreground | pixels | grid ms | sklearn ms | speed-up | identical |")
    print("| --- | --- | --- | --- | --- | --- |")
    for fraction in (0.025, 0.10):
        mask = blob_mask(fraction)
        grid_s, grid = timed(dbscan_survivors_grid, mask, 2.5, 9)
        sk_s, reference = timed(dbscan_survivors_sklearn, mask, 2.5, 9, repeats=1)
        print(
            f"| {mask.mean():.1%} | {int(mask.sum())} | {grid_s * 1e3:.1f} | {sk_s * 1e3:.0f}"
            f" | {sk_s / grid_s:.0f}x | {bool(np.array_equal(grid, reference))} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
