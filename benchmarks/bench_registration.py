"""The registration test bed: each registration option's time per frame and accuracy, per clip.

Run:  .venv/bin/python benchmarks/bench_registration.py [--size 1024] [--frames 40]
      [--seed 1000] [--clips viso,baboon,squares,viso-still,baboon-still]
      [--cdnet ROOT] [--cdnet-frames 300]

Clips: the built-in scenes, whose renderer's camera is known exactly (``camera(t)``),
moving (``viso``, ``baboon``, ``squares`` with 1 px jitter, and the scene family's
kinds by name, e.g. ``baboon-illumination``) and still (``viso-still``,
``baboon-still``); and with ``--cdnet ROOT`` every CDnet video found there, read from
its first frame (``baseline`` videos are still cameras: their true motion is the
identity; for the others only the residual is known).

Per option, on one OpenCV thread, the options registering the same frame in turn
(so that machine noise falls on all alike):

- ``ms``: median time of ``register`` per frame (the first frame left out);
- ``step px``: mean corner error of the frame-to-frame homography against the truth;
- ``drift px``: corner error of the chained homography into the first frame (as the
  compensated baselines accumulate it) against the truth, at the last frame, and its
  largest over the clip;
- ``residual``: mean absolute grey difference between each frame and the previous one
  warped by the estimate, over the static pixels (CDnet label 0 inside ``ROI.bmp``;
  every pixel of a scene), against the same with no warp (``identity``).

Scene seeds: 1000 by default, the selection split's first seed (options are chosen
there); report on 2000. CDnet's ``baseline/highway``, ``baseline/pedestrians`` and
``cameraJitter/traffic`` are reserved for reporting: never choose on them.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from spot_framework.registry import get_catalogue

OPTIONS: dict[str, tuple[str, dict[str, Any]]] = {
    # label: (stage, config)
    "thesis (homography chain, n 1000)": ("spot.homography", {}),
    "homography keyframe, n 1000": ("spot.homography", {"mode": "keyframe"}),
    "+reg's (homography chain, n 500)": ("spot.homography", {"history": 3, "n": 500}),
    "flow keyframe (generic.flow defaults)": ("generic.flow", {}),
    "flow chain": ("generic.flow", {"mode": "chain"}),
    "flow keyframe, affine": ("generic.flow", {"model": "affine"}),
}


@dataclass
class Clip:
    name: str
    frames: Callable[[], Iterator[np.ndarray]]
    camera: Callable[[int], np.ndarray] | None  # frame t's world -> frame map, when known
    static: Callable[[int], np.ndarray | None] = field(default=lambda index: None)


def scene_clips(names: list[str], size: int, frames: int, seed: int) -> list[Clip]:
    from spot_framework.datasets import scenes
    from spot_framework.datasets.synthetic import SquaresOptions, SquaresSequence

    clips = []
    for name in names:
        if name == "squares":
            options = SquaresOptions(frames=frames, size=size, squares=size // 10, jitter=1.0)
            sequence: Any = SquaresSequence(options)
        elif name in scenes.FAMILY and "trajectories" not in scenes.FAMILY[name][1]:
            preset, extra = scenes.FAMILY[name]
            sequence = scenes.SceneSequence(
                scenes.PRESETS[preset],
                scenes.SceneOptions(frames=frames, size=size, seed=seed, **extra),  # type: ignore[arg-type]
            )
        else:
            preset, _, variant = name.partition("-")
            sequence = scenes.SceneSequence(
                scenes.PRESETS[preset],
                scenes.SceneOptions(frames=frames, size=size, seed=seed, still=variant == "still"),
            )
        clips.append(
            Clip(name, lambda s=sequence: (_gray(f.image) for f in s.frames()), sequence.camera)
        )
    return clips


def cdnet_clips(root: str, frames: int) -> list[Clip]:
    from spot_framework.datasets.cdnet import open_cdnet

    dataset = open_cdnet(root, {"frames": str(frames)} if frames else {})
    clips = []
    for sequence in dataset.sequences():
        truth = sequence.pixel_truth

        def static(index: int, truth: Any = truth) -> np.ndarray | None:
            if not truth.scored(index):
                return None
            mask = truth.labels(index) == 0
            return mask & (truth.roi > 0) if truth.roi is not None else mask

        still = sequence.category == "baseline"
        clips.append(
            Clip(
                f"{sequence.category}/{sequence.name}",
                lambda s=sequence: (_gray(f.image) for f in s.frames()),
                (lambda index: np.eye(3)) if still else None,
                static,
            )
        )
    return clips


def _gray(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image


def corner_error(estimated: np.ndarray, true: np.ndarray, width: int, height: int) -> float:
    corners = np.array([[0, 0, 1], [width, 0, 1], [width, height, 1], [0, height, 1]], float)
    a = corners @ estimated.T
    b = corners @ true.T
    return float(np.linalg.norm(a[:, :2] / a[:, 2:] - b[:, :2] / b[:, 2:], axis=1).mean())


def residual(current: np.ndarray, previous: np.ndarray, step: np.ndarray, static: Any) -> float:
    height, width = current.shape
    warped = cv2.warpPerspective(previous, step, (width, height), flags=cv2.INTER_LINEAR)
    inside = cv2.warpPerspective(
        np.ones_like(previous), step, (width, height), flags=cv2.INTER_NEAREST
    ).astype(bool)
    keep = inside if static is None else inside & static
    keep[:2], keep[-2:], keep[:, :2], keep[:, -2:] = False, False, False, False
    diff = np.abs(current.astype(np.float32) - warped.astype(np.float32))
    return float(diff[keep].mean()) if keep.any() else float("nan")


def measure(clip: Clip, labels: list[str]) -> dict[str, dict[str, float]]:
    catalogue = get_catalogue()
    stages = {}
    for label in labels:
        stage_name, config = OPTIONS[label]
        cls = catalogue.stage("registration", stage_name).cls
        stages[label] = cls(cls.Config(**config))
    seconds: dict[str, list[float]] = {label: [] for label in labels}
    steps: dict[str, list[float]] = {label: [] for label in labels}
    drift: dict[str, list[float]] = {label: [] for label in labels}
    residuals: dict[str, list[float]] = {label: [] for label in [*labels, "identity"]}
    to_first = {label: np.eye(3) for label in labels}
    previous: np.ndarray | None = None
    first_camera = clip.camera(0) if clip.camera else None
    for index, image in enumerate(clip.frames()):
        height, width = image.shape
        static = clip.static(index)
        for label, stage in stages.items():
            start = time.perf_counter()
            motion = stage.register(image)
            elapsed = time.perf_counter() - start
            if index == 0:
                continue
            seconds[label].append(elapsed)
            step = motion.previous_to_current
            to_first[label] = to_first[label] @ np.linalg.inv(step)
            if clip.camera is not None and first_camera is not None:
                now = clip.camera(index)
                true_step = now @ np.linalg.inv(clip.camera(index - 1))
                steps[label].append(corner_error(step, true_step, width, height))
                true_to_first = first_camera @ np.linalg.inv(now)
                drift[label].append(corner_error(to_first[label], true_to_first, width, height))
            if previous is not None and (static is not None or clip.camera is None):
                residuals[label].append(residual(image, previous, step, static))
        if index and previous is not None and (static is not None or clip.camera is None):
            residuals["identity"].append(residual(image, previous, np.eye(3), static))
        previous = image
    rows: dict[str, dict[str, float]] = {}
    for label in labels:
        row = {"ms": statistics.median(seconds[label]) * 1e3}
        if steps[label]:
            row |= {
                "step px": float(np.mean(steps[label])),
                "drift px": drift[label][-1],
                "max drift px": max(drift[label]),
            }
        if residuals[label]:
            row["residual"] = float(np.mean(residuals[label]))
        rows[label] = row
    if residuals["identity"]:
        rows["identity"] = {"residual": float(np.mean(residuals["identity"]))}
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--clips", default="viso,baboon,squares,viso-still,baboon-still")
    parser.add_argument("--options", default=",".join(str(i) for i in range(len(OPTIONS))))
    parser.add_argument("--cdnet", default="", help="a CDnet root: its videos are clips too")
    parser.add_argument("--cdnet-frames", type=int, default=0, help="first N frames (0: all)")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    every = list(OPTIONS)
    labels = [every[int(i)] for i in args.options.split(",") if i]
    clips = scene_clips([c for c in args.clips.split(",") if c], args.size, args.frames, args.seed)
    if args.cdnet:
        clips += cdnet_clips(args.cdnet, args.cdnet_frames)
    columns = ["ms", "step px", "drift px", "max drift px", "residual"]
    print(f"size {args.size}, {args.frames} frames, seed {args.seed}, one OpenCV thread")
    for clip in clips:
        rows = measure(clip, labels)
        print(f"\n### {clip.name}\n")
        print("| option | " + " | ".join(columns) + " |")
        print("| --- |" + " --- |" * len(columns))
        for label, row in rows.items():
            cells = [f"{row[c]:.3f}" if c in row else "" for c in columns]
            print(f"| {label} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
