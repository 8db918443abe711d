"""Spot's descriptor matching: OpenCV's cross-checked brute force against ours.

Run:  .venv/bin/python benchmarks/bench_matching.py [--frames 40] [--size 512]

``spot.homography`` matched ORB descriptors with ``cv2.BFMatcher(NORM_HAMMING,
crossCheck=True)``; it now uses ``cross_check_match``, which gives the same matches
(asserted here on every pair, and in the tests) from one distance matrix instead of
two nearest-neighbour searches. Both run on the same descriptors (consecutive
frames of a synthetic-viso sequence, as the stage computes them), in the same
process, alternated over 5 rounds, one OpenCV thread. Reported: median ms per frame
pair and the ratio.
"""

from __future__ import annotations

import argparse
import statistics
import time

import cv2
import numpy as np

from spot_framework.datasets import open_dataset
from spot_stages.homography import Homography, cross_check_match


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--size", type=int, default=512)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    spec = f"synthetic-viso:frames={args.frames},size={args.size},seed=1"
    (sequence,) = open_dataset(spec).sequences()
    stage = Homography()
    grey = [
        cv2.cvtColor(f.image, cv2.COLOR_BGR2GRAY) if f.image.ndim == 3 else f.image
        for f in sequence.frames()
    ]
    features = [stage.features(image) for image in grey]
    pairs = [(a.descriptors, b.descriptors) for a, b in zip(features, features[1:], strict=False)]
    matcher = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True)
    for query, train in pairs:  # the same matches, in the same order
        expected = [(m.queryIdx, m.trainIdx, int(m.distance)) for m in matcher.match(query, train)]
        found = list(zip(*(a.tolist() for a in cross_check_match(query, train)), strict=True))
        assert found == expected, "cross_check_match differs from OpenCV"

    def opencv() -> None:
        for query, train in pairs:
            matcher.match(query, train)

    def ours() -> None:
        for query, train in pairs:
            cross_check_match(query, train)

    times: dict[str, list[float]] = {"opencv": [], "ours": []}
    for _ in range(5):
        for name, run in (("opencv", opencv), ("ours", ours)):
            start = time.perf_counter()
            run()
            times[name].append((time.perf_counter() - start) / len(pairs) * 1e3)
    before, after = statistics.median(times["opencv"]), statistics.median(times["ours"])
    count = int(np.median([len(f.points) for f in features]))
    print(
        f"| matching, {count} descriptors a frame ({args.size} px) | OpenCV {before:.1f} ms "
        f"| ours {after:.1f} ms | {before / after:.2f}x |"
    )


if __name__ == "__main__":
    main()
