"""Per-frame time of each background model at 1024x1024, as a ratio to MOG2.

Run:  .venv/bin/python benchmarks/bench_baselines.py [--size 1024] [--frames 40]

All models see the same pre-rendered grey frames (synthetic-viso, with camera
jitter), interleaved frame by frame in one process. The ``+reg`` overhead is compared
with its budget measured in the same run: one registration (spot.homography,
500 keypoints) plus two bilinear warps of the frame with that frame's homography.
"""

from __future__ import annotations

import argparse
import statistics
import time

import cv2
import numpy as np

from spot_framework import create_stage
from spot_framework.datasets import open_dataset
from spot_framework.types import Motion

MODELS = {
    "opencv.mog2": {},
    "baseline.frame_difference": {},
    "opencv.knn": {},
    "baseline.vibe": {},
    "baseline.sigma_delta": {},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--frames", type=int, default=40)
    args = parser.parse_args()
    (sequence,) = open_dataset(
        f"synthetic-viso:frames={args.frames},size={args.size},seed=1"
    ).sequences()
    frames = [cv2.cvtColor(f.image, cv2.COLOR_BGR2GRAY) for f in sequence.frames()]
    registration = create_stage("registration", "spot.homography", history=1, n=500)
    motions, reg_times = [], []
    for frame in frames:
        start = time.perf_counter()
        motions.append(registration.register(frame))
        reg_times.append(time.perf_counter() - start)
    stages = {}
    for name, extra in MODELS.items():
        stages[name] = create_stage("background", name, **extra)
        stages[name + "+reg"] = create_stage("background", name, compensate=True, **extra)
    times: dict[str, list[float]] = {n: [] for n in stages}
    warp_times = []
    for index, (frame, motion) in enumerate(zip(frames, motions, strict=True)):
        for name, stage in stages.items():
            start = time.perf_counter()
            stage.apply(frame, motion if name.endswith("+reg") else Motion())
            if index >= 5:
                times[name].append(time.perf_counter() - start)
        # the budget's two warps use this frame's real homography (a near-identity
        # warp keeps every pixel inside; an arbitrary matrix would map most outside)
        homography = np.linalg.inv(motion.previous_to_current)
        start = time.perf_counter()
        for _ in range(2):
            cv2.warpPerspective(frame, homography, (args.size, args.size), flags=cv2.INTER_LINEAR)
        warp_times.append(time.perf_counter() - start)
    mog2 = statistics.median(times["opencv.mog2"])
    budget = statistics.median(reg_times[5:]) + statistics.median(warp_times)
    print(
        f"frames {args.size}x{args.size}, {len(frames) - 5} timed; MOG2 {mog2 * 1e3:.1f} ms; "
        f"+reg budget (one registration + two warps) {budget * 1e3:.1f} ms"
    )
    registration_ms = statistics.median(reg_times[5:])
    print(
        "| model | ms per frame | ratio to MOG2 | +reg model ms | +reg overhead ms "
        "(registration + warps) | overhead / budget |"
    )
    print("| --- | --- | --- | --- | --- | --- |")
    for name in MODELS:
        plain = statistics.median(times[name])
        compensated = statistics.median(times[name + "+reg"])
        overhead = registration_ms + compensated - plain
        print(
            f"| {name} | {plain * 1e3:.1f} | {plain / mog2:.2f}x | {compensated * 1e3:.1f} | "
            f"{overhead * 1e3:.1f} | {overhead / budget:.2f} |"
        )


if __name__ == "__main__":
    main()
