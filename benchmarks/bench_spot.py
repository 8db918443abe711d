"""Spot's per-frame time by stage, as a ratio to OpenCV MOG2 on the same frames.

Run:  .venv/bin/python benchmarks/bench_spot.py [--sizes 512,1024] [--frames 40]
      [--method spot-plus] [--threads 1]

Both methods see the same pre-rendered frames in the same process, alternating
frame by frame, so that machine noise affects both alike. Reported: median ms per
frame after warm-up, per stage for Spot, and the ratio Spot / MOG2 (MOG2's own
background stage, and the whole ``mog2`` method).
"""

from __future__ import annotations

import argparse
import statistics

from spot_framework import load_method
from spot_framework.datasets.synthetic import SquaresOptions, SquaresSequence


def measure(
    size: int, frames: int, mode: str, overrides: dict[str, object], method: str = "spot"
) -> dict[str, float]:
    sequence = SquaresSequence(
        SquaresOptions(frames=frames, size=size, squares=size // 10, contrast=20, jitter=1.0)
    )
    images = [f for f in sequence.frames()]
    # as a run on these frames: each method's [scale] values at the squares' size
    size_prior = sequence.object_size
    spot = load_method(method, {"registration.mode": mode, **overrides}).at_scale(size_prior)
    spot = spot.pipeline()
    mog2 = load_method("mog2").at_scale(size_prior).pipeline()
    spot.reset()
    mog2.reset()
    spot_stage: dict[str, list[float]] = {}
    spot_total, mog2_total, mog2_background = [], [], []
    warm = 10
    for frame in images:
        a = spot.process(frame)
        b = mog2.process(frame)
        if frame.index < warm:
            continue
        for kind, seconds in a.seconds.items():
            spot_stage.setdefault(kind, []).append(seconds)
        spot_total.append(a.total_seconds)
        mog2_total.append(b.total_seconds)
        mog2_background.append(b.seconds["background"])
    row = {f"spot.{k}": statistics.median(v) * 1e3 for k, v in spot_stage.items()}
    row["spot"] = statistics.median(spot_total) * 1e3
    row["mog2.background"] = statistics.median(mog2_background) * 1e3
    row["mog2"] = statistics.median(mog2_total) * 1e3
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="512,1024")
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--modes", default="chain,direct")
    parser.add_argument("--set", default="", help="spot overrides, e.g. background.h=8")
    parser.add_argument("--method", default="spot", help="a Spot method: spot, spot-plus")
    parser.add_argument(
        "--threads", type=int, default=0, help="OpenCV threads (0: OpenCV's default, all cores)"
    )
    args = parser.parse_args()
    if args.threads:
        import cv2

        cv2.setNumThreads(args.threads)
    stages = ["preprocessor", "registration", "background", "denoiser", "regions", "associator"]
    print(
        "| size | registration mode | "
        + " | ".join(stages)
        + " | Spot total | MOG2 stage | MOG2 method | Spot / MOG2 stage | Spot / MOG2 method |"
    )
    print("|" + " --- |" * (len(stages) + 7))
    for size in (int(s) for s in args.sizes.split(",")):
        for mode in args.modes.split(","):
            from spot_framework.methods import parse_overrides

            overrides = parse_overrides(args.set) if args.set else {}
            row = measure(size, args.frames, mode, overrides, args.method)
            cells = [f"{row[f'spot.{k}']:.1f}" for k in stages]
            print(
                f"| {size} | {mode} | "
                + " | ".join(cells)
                + f" | {row['spot']:.1f} | {row['mog2.background']:.1f} | {row['mog2']:.1f}"
                + f" | {row['spot'] / row['mog2.background']:.2f}x"
                + f" | {row['spot'] / row['mog2']:.2f}x |",
                flush=True,
            )


if __name__ == "__main__":
    main()
