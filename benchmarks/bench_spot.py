"""Spot's per-frame time by stage, as a ratio to OpenCV MOG2 on the same frames.

Run:  .venv/bin/python benchmarks/bench_spot.py [--sizes 512,1024] [--frames 40]
      [--method spot-plus] [--threads 1] [--scene squares|viso|baboon] [--repeat 5]

Both methods see the same pre-rendered frames in the same process, alternating
frame by frame, so that machine noise affects both alike, each driven by
``Pipeline.run`` as a run drives it. Reported: median ms per frame after warm-up, per
stage for Spot; each method's whole time per frame (the wall time of yielding a
frame's result, which with ``Pipeline.run``'s overlap is less than the sum of the
stages); and the ratio Spot / MOG2 (MOG2's own background stage, and the whole
``mog2`` method). With ``--repeat N`` the measure is
repeated N times (fresh pipelines, the same frames) and the median of the N ratios is
printed with their range.

Scenes: ``squares`` (the default: textured squares on a textured ground, 1 px camera
jitter), and the built-in ``viso`` and ``baboon`` scenes (selection seed 1000).
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

from spot_framework import load_method
from spot_framework.datasets import open_dataset
from spot_framework.datasets.synthetic import SquaresOptions, SquaresSequence
from spot_framework.types import Frame

SCENES = {
    "viso": "synthetic-viso:size={size},frames={frames},seed=1000",
    "baboon": "synthetic-baboon:size={size},frames={frames},seed=1000",
}


def scene(name: str, size: int, frames: int) -> tuple[list[Frame], float | None]:
    """The frames of a scene, and its declared object size."""
    sequence: Any
    if name == "squares":
        sequence = SquaresSequence(
            SquaresOptions(frames=frames, size=size, squares=size // 10, contrast=20, jitter=1.0)
        )
    else:
        (sequence,) = list(open_dataset(SCENES[name].format(size=size, frames=frames)).sequences())[
            :1
        ]
    return list(sequence.frames()), sequence.object_size


def measure(
    images: list[Frame],
    size_prior: float | None,
    mode: str,
    overrides: dict[str, object],
    method: str = "spot",
    overlap: bool | None = None,
) -> dict[str, float]:
    # as a run on these frames: each method's [scale] values at the scene's object size
    spot = load_method(method, {"registration.mode": mode, **overrides}).at_scale(size_prior)
    spot = spot.pipeline()
    mog2 = load_method("mog2").at_scale(size_prior).pipeline()
    # as a run drives them: Pipeline.run, which overlaps registering the next frame
    # with the later stages when the thread budget allows (``overlap``)
    choice = {} if overlap is None else {"overlap": overlap}  # (None: as a run decides)
    spot_frames = spot.run(images, **choice)
    mog2_frames = mog2.run(images, **choice)
    spot_stage: dict[str, list[float]] = {}
    spot_total, mog2_total, mog2_background = [], [], []
    warm = 10
    clock = time.perf_counter
    for frame in images:
        start = clock()
        a = next(spot_frames)
        middle = clock()
        b = next(mog2_frames)
        end = clock()
        if frame.index < warm:
            continue
        for kind, seconds in a.seconds.items():
            spot_stage.setdefault(kind, []).append(seconds)
        spot_total.append(middle - start)
        mog2_total.append(end - middle)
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
    parser.add_argument("--scene", default="squares", choices=["squares", *SCENES])
    parser.add_argument("--repeat", type=int, default=1, help="measures per size and mode")
    parser.add_argument(
        "--overlap",
        choices=["auto", "on", "off"],
        default="auto",
        help="Pipeline.run's overlap of registration with the later stages (auto: with "
        "two or more threads)",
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
            images, size_prior = scene(args.scene, size, args.frames)
            overlap = {"auto": None, "on": True, "off": False}[args.overlap]
            ratios = []
            for _ in range(args.repeat):
                row = measure(images, size_prior, mode, overrides, args.method, overlap)
                ratios.append(row["spot"] / row["mog2"])
                cells = [f"{row[f'spot.{k}']:.1f}" for k in stages]
                print(
                    f"| {size} | {mode} | "
                    + " | ".join(cells)
                    + f" | {row['spot']:.1f} | {row['mog2.background']:.1f} | {row['mog2']:.1f}"
                    + f" | {row['spot'] / row['mog2.background']:.2f}x"
                    + f" | {row['spot'] / row['mog2']:.2f}x |",
                    flush=True,
                )
            if args.repeat > 1:
                print(
                    f"\n{args.method} / mog2 method, {args.scene} {size} {mode}: median "
                    f"{statistics.median(ratios):.2f}x over {args.repeat} runs "
                    f"({min(ratios):.2f}-{max(ratios):.2f}x)\n",
                    flush=True,
                )


if __name__ == "__main__":
    main()
