"""How well a compensated method's background stays aligned on a real jittering clip.

Run:  .venv/bin/python benchmarks/check_jitter.py cdnet:/data/devset:videos=traffic
      [--method mog2+reg] [--frames 0]

A ``+reg`` method runs its background model in a stabilised reference frame: each
frame is warped into the reference (the first frame, until a re-anchoring) by the
chained estimates of its registration stage. This replays that chain exactly as
``generic.compensation.Stabiliser`` builds it (the still-camera rule included: the
frame is not warped until it has moved ``still_below`` px) and measures, frame by
frame, what is left: the translation between the frame the model sees and the
reference, by phase correlation (Hanning window) over the whole frame, before the
warp (the camera's own jitter) and after it (the residual). It prints their
percentiles over the scored frames, the share of frames whose residual exceeds
0.5 and 1 px, and the worst frames; ``--csv`` writes every frame's figures.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import cv2
import numpy as np

from spot_framework.datasets import open_dataset
from spot_framework.generic.compensation import corner_shift
from spot_framework.geometry import warp
from spot_framework.methods import load_method


def displacement(
    reference: np.ndarray, points: np.ndarray, image: np.ndarray, static: np.ndarray
) -> float:
    """The median displacement, px, of the reference's ``points`` followed into ``image``
    (pyramidal Lucas-Kanade, 4 levels), over those that land on a pixel ``static`` in
    ``image`` (not on an object passing in front); NaN when fewer than 20 remain."""
    moved, status, _ = cv2.calcOpticalFlowPyrLK(
        reference, image, points, None, winSize=(21, 21), maxLevel=4
    )
    ok = status.reshape(-1).astype(bool)
    landed = np.round(moved.reshape(-1, 2)).astype(int)
    height, width = static.shape
    inside = (
        (landed[:, 0] >= 0) & (landed[:, 0] < width) & (landed[:, 1] >= 0) & (landed[:, 1] < height)
    )
    ok &= inside
    ok[ok] &= static[landed[ok, 1], landed[ok, 0]]
    if ok.sum() < 20:
        return float("nan")
    return float(np.median(np.linalg.norm((moved - points).reshape(-1, 2)[ok], axis=1)))


def difference(reference: np.ndarray, image: np.ndarray, static: np.ndarray) -> float:
    """Mean absolute grey difference over the ``static`` pixels, away from the border."""
    keep = static.copy()
    keep[:8], keep[-8:], keep[:, :8], keep[:, -8:] = False, False, False, False
    diff = np.abs(reference.astype(np.float32) - image.astype(np.float32))
    return float(diff[keep].mean()) if keep.any() else float("nan")


def measure(spec: str, method_name: str, frames: int) -> list[dict[str, float]]:
    method = load_method(method_name)
    stages = method.pipeline().stages
    preprocessor, registration = stages["preprocessor"], stages["registration"]
    background = stages["background"]
    still_below = float(getattr(background.config, "still_below", 0.0))
    (sequence,) = open_dataset(spec).sequences()
    scored = getattr(sequence, "scored_frames", range(sequence.num_frames))
    for stage in (preprocessor, registration):
        stage.reset()
    rows: list[dict[str, float]] = []
    reference: np.ndarray | None = None
    to_reference = np.eye(3)
    moving = False
    anchor: tuple[np.ndarray, ...] | None = None
    truth = getattr(sequence, "pixel_truth", None)
    for frame in sequence.frames():
        if frames and frame.index >= frames:
            break
        image = preprocessor.preprocess(frame.image)
        motion = registration.register(image)
        height, width = image.shape[:2]
        if reference is None:
            reference = image
            continue
        to_reference = to_reference @ np.linalg.inv(motion.previous_to_current)
        moving = moving or corner_shift(to_reference, width, height) >= max(still_below, 1e-9)
        seen = (
            warp(
                image,
                to_reference,
                (width, height),
                flags=cv2.INTER_LINEAR,
                border_mode=cv2.BORDER_REPLICATE,
            )
            if moving
            else image
        )
        if frame.index not in scored:
            continue
        static = (
            truth.labels(frame.index) == 0 if truth is not None else np.ones((height, width), bool)
        )
        static_seen = (
            warp(static.view(np.uint8), to_reference, (width, height), flags=cv2.INTER_NEAREST)
            if moving
            else static.view(np.uint8)
        ).astype(bool)
        if anchor is None:
            raw_points = cv2.goodFeaturesToTrack(image, 400, 0.01, 7, mask=static.view(np.uint8))
            seen_points = cv2.goodFeaturesToTrack(
                seen, 400, 0.01, 7, mask=static_seen.view(np.uint8)
            )
            anchor = (image, seen, raw_points, seen_points, static, static_seen)
            continue
        raw0, seen0, raw_points, seen_points, static0, static_seen0 = anchor
        rows.append(
            {
                "frame": frame.index,
                "jitter_px": displacement(raw0, raw_points, image, static),
                "residual_px": displacement(seen0, seen_points, seen, static_seen),
                "estimate_px": corner_shift(to_reference, width, height),
                "jitter_grey": difference(raw0, image, static0 & static),
                "residual_grey": difference(seen0, seen, static_seen0 & static_seen),
                "warped": float(moving),
            }
        )
    return rows


def summary(rows: list[dict[str, float]]) -> str:
    lines = [
        f"{len(rows)} scored frames",
        "| from the reference | median | 90th | 99th | max | > 0.5 px | > 1 px | grey diff |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, key in (("before the warp (jitter)", "jitter"), ("after it (residual)", "residual")):
        values = np.array([r[f"{key}_px"] for r in rows])
        values = values[np.isfinite(values)]
        grey = float(np.nanmean([r[f"{key}_grey"] for r in rows]))
        p50, p90, p99 = np.percentile(values, [50, 90, 99])
        lines.append(
            f"| {name}, px | {p50:.2f} | {p90:.2f} | {p99:.2f} | {values.max():.2f} | "
            f"{(values > 0.5).mean():.0%} | {(values > 1).mean():.0%} | {grey:.1f} |"
        )
    estimate = np.array([r["estimate_px"] for r in rows])
    warped = float(np.mean([r["warped"] for r in rows]))
    lines.append(
        f"the compensator's estimate of the camera's displacement (its largest corner "
        f"shift, px): median {np.median(estimate):.2f}, max {estimate.max():.2f}; frames "
        f"warped: {warped:.0%} (on a still camera the estimate is the error itself)"
    )
    worst = sorted(rows, key=lambda r: -r["residual_px"])[:5]
    lines.append(
        "worst residuals: "
        + ", ".join(f"frame {int(r['frame']) + 1} {r['residual_px']:.2f} px" for r in worst)
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset", help="one video, e.g. cdnet:/data/devset:videos=traffic")
    parser.add_argument("--method", default="mog2+reg", help="a compensated method")
    parser.add_argument("--frames", type=int, default=0, help="the first N frames (0: all)")
    parser.add_argument("--csv", type=Path, help="write every frame's figures here")
    args = parser.parse_args(argv)
    rows = measure(args.dataset, args.method, args.frames)
    if args.csv:
        with open(args.csv, "w", newline="", encoding="utf-8") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    print(f"{args.method} on {args.dataset}")
    print(summary(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
