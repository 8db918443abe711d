"""A registration stage's answers on a fixed set of frames, saved, and two saves compared.

Run at one commit, then at another (for instance a worktree of the older one put first
on ``PYTHONPATH``), then compare:

    .venv/bin/python benchmarks/check_registration.py --save /tmp/after.npz
    PYTHONPATH=/tmp/old:/tmp/old/plugins .venv/bin/python \\
        benchmarks/check_registration.py --save /tmp/before.npz
    .venv/bin/python benchmarks/check_registration.py --compare /tmp/before.npz /tmp/after.npz

The frames: the built-in viso-like, baboon-like and squares scenes (1 px jitter) at
``--size`` (1024), ``--frames`` (24) each, selection seed 1000, through the method's
own preprocessor. The stage: the method's registration (``--method``, default
``spot``, the thesis's ``spot.homography``) with its configuration. Saved: every
frame's homographies and success flags, and the median time of ``register`` per frame
on one OpenCV thread (or ``--threads``).

``--compare`` prints, per clip, the largest corner displacement between the two
saves' homographies (px, at the frame's four corners) and whether the success flags
agree, and exits 1 when the displacement exceeds ``--tolerance`` (0 by default:
identical to the last bit) or a flag differs.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import cv2
import numpy as np

from spot_framework import load_method
from spot_framework.datasets import open_dataset

CLIPS = {
    "viso": "synthetic-viso:size={size},frames={frames},seed=1000",
    "baboon": "synthetic-baboon:size={size},frames={frames},seed=1000",
    "squares": "synthetic-squares:size={size},frames={frames},seed=1000,jitter=1.0",
}


def save(path: str, method: str, size: int, frames: int) -> None:
    pipeline = load_method(method).pipeline()
    preprocessor = pipeline.stages["preprocessor"]
    registration = pipeline.stages["registration"]
    arrays: dict[str, np.ndarray] = {}
    for clip, spec in CLIPS.items():
        (sequence,) = list(open_dataset(spec.format(size=size, frames=frames)).sequences())[:1]
        images = [preprocessor.preprocess(frame.image) for frame in sequence.frames()]
        registration.reset()
        homographies, flags, seconds = [], [], []
        for index, image in enumerate(images):
            start = time.perf_counter()
            motion = registration.register(image)
            if index:
                seconds.append(time.perf_counter() - start)
            stack = np.zeros((64, 3, 3))
            stack[: len(motion)] = motion.homographies
            homographies.append(stack)
            success = np.zeros(64, bool)
            success[: len(motion)] = motion.success
            flags.append(success)
            arrays[f"{clip}.lengths"] = np.append(arrays.get(f"{clip}.lengths", []), len(motion))
        arrays[f"{clip}.homographies"] = np.array(homographies)
        arrays[f"{clip}.success"] = np.array(flags)
        arrays[f"{clip}.ms"] = np.array(statistics.median(seconds) * 1e3)
        print(f"{clip}: {len(images)} frames, {float(arrays[f'{clip}.ms']):.2f} ms per frame")
    np.savez(path, **arrays)  # type: ignore[arg-type]


def corners_moved(a: np.ndarray, b: np.ndarray, size: int) -> float:
    """The largest distance between the images of the frame's corners under a and b."""
    corners = np.array([[0, 0, 1], [size, 0, 1], [size, size, 1], [0, size, 1]], float)
    pa = corners @ a.reshape(-1, 3, 3).transpose(0, 2, 1)
    pb = corners @ b.reshape(-1, 3, 3).transpose(0, 2, 1)
    valid = (np.abs(pa[..., 2]) > 0) & (np.abs(pb[..., 2]) > 0)
    moved = np.linalg.norm(
        pa[..., :2] / np.where(valid, pa[..., 2], 1)[..., None]
        - pb[..., :2] / np.where(valid, pb[..., 2], 1)[..., None],
        axis=-1,
    )
    return float(moved[valid].max(initial=0.0))


def compare(before: str, after: str, size: int, tolerance: float) -> int:
    a, b = np.load(before), np.load(after)
    worst = 0
    for clip in CLIPS:
        ha, hb = a[f"{clip}.homographies"], b[f"{clip}.homographies"]
        lengths_agree = np.array_equal(a[f"{clip}.lengths"], b[f"{clip}.lengths"])
        flags_agree = np.array_equal(a[f"{clip}.success"], b[f"{clip}.success"])
        identical = lengths_agree and np.array_equal(ha, hb)
        used = ~np.all(ha == 0, axis=(2, 3)) | ~np.all(hb == 0, axis=(2, 3))
        moved = corners_moved(ha[used], hb[used], size)
        print(
            f"{clip}: {'identical' if identical else f'corners moved up to {moved:.2e} px'}, "
            f"flags {'agree' if flags_agree else 'differ'}; "
            f"ms per frame {float(a[f'{clip}.ms']):.2f} -> {float(b[f'{clip}.ms']):.2f}"
        )
        if not (lengths_agree and flags_agree) or moved > tolerance:
            worst = 1
    return worst


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    action = parser.add_mutually_exclusive_group(required=True)
    action.add_argument("--save", metavar="FILE")
    action.add_argument("--compare", nargs=2, metavar=("BEFORE", "AFTER"))
    parser.add_argument("--method", default="spot")
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--threads", type=int, default=1, help="OpenCV threads (0: default)")
    parser.add_argument("--tolerance", type=float, default=0.0, help="px, for --compare")
    args = parser.parse_args()
    if args.compare:
        before, after = args.compare
        return compare(before, after, args.size, args.tolerance)
    if args.threads:
        cv2.setNumThreads(args.threads)
    save(args.save, args.method, args.size, args.frames)
    return 0


if __name__ == "__main__":
    sys.exit(main())
