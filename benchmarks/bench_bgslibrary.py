"""What the worker process costs: a BGSLibrary stage against pybgs called in-process.

Runs each algorithm on the same frames twice, side by side in this process: through
its ``bgslibrary.*`` stage (a worker process, frames and masks over a pipe) and
directly (``pybgs`` imported here, its prints going to this process's output). Prints
the CPU-independent ratio of wall time per frame, stage over direct, and the
difference in milliseconds. Needs the BGSLibrary plugin installed (plugins/bgslibrary).

    python benchmarks/bench_bgslibrary.py --size 320x240 --frames 300
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from spot_bgslibrary import algorithms as alg
from spot_bgslibrary import stages as bgs
from spot_framework.types import Motion

STAGES = [bgs.Asbl, bgs.Vibe, bgs.Subsense]


def clip(width: int, height: int, frames: int) -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    background = rng.integers(30, 200, (height, width, 3), dtype=np.uint8)
    out = []
    for t in range(frames):
        frame = background.copy()
        x = (5 * t) % (width - 20)
        frame[height // 2 : height // 2 + 12, x : x + 20] = 240
        noise = rng.integers(-4, 5, frame.shape)
        out.append(np.clip(frame + noise, 0, 255).astype(np.uint8))
    return out


def through_stage(stage_class: type[bgs.BgsBackground], frames: list[np.ndarray]) -> float:
    stage = stage_class(stage_class.Config(warm_up=0))
    motion = Motion.empty()
    stage.apply(frames[0], motion)  # the worker starts on the first frame: not timed
    start = time.perf_counter()
    for frame in frames[1:]:
        stage.apply(frame, motion)
    seconds = time.perf_counter() - start
    stage.reset()
    return seconds / (len(frames) - 1)


def direct(stage_class: type[bgs.BgsBackground], frames: list[np.ndarray]) -> float:
    import pybgs

    here = os.getcwd()
    with tempfile.TemporaryDirectory() as folder:
        os.chdir(folder)
        try:
            os.mkdir("config")
            config = stage_class.Config()
            with open(f"config/{stage_class.algorithm}.xml", "w") as file:
                file.write(alg.xml_text(config))
            model = getattr(pybgs, stage_class.algorithm)()
            model.apply(frames[0])
            start = time.perf_counter()
            for frame in frames[1:]:
                _ = np.asarray(model.apply(frame)) >= 128  # as the stage binarises
            seconds = time.perf_counter() - start
            del model
        finally:
            os.chdir(here)
    return seconds / (len(frames) - 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", default="320x240", help="WIDTHxHEIGHT")
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3, help="best of this many")
    args = parser.parse_args()
    width, height = (int(n) for n in args.size.split("x"))
    frames = clip(width, height, args.frames)
    print(f"{args.size}, {args.frames} frames, best of {args.repeats}")
    print("| algorithm | stage ms/frame | direct ms/frame | stage / direct | difference ms |")
    print("| --- | --- | --- | --- | --- |")
    for stage_class in STAGES:
        ours = min(through_stage(stage_class, frames) for _ in range(args.repeats))
        theirs = min(direct(stage_class, frames) for _ in range(args.repeats))
        print(
            f"| {stage_class.algorithm} | {ours * 1e3:.2f} | {theirs * 1e3:.2f} | "
            f"{ours / theirs:.3f} | {(ours - theirs) * 1e3:+.2f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
