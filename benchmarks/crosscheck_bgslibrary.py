"""The project's ``baseline.vibe`` and ``baseline.sigma_delta`` beside BGSLibrary's.

Both sides see the same grey frames of a CDnet video (BGSLibrary's as three equal
channels, which is what it takes), with no warm-up, no denoiser and the parameters
matched as far as the two implementations allow. Prints, per pair, the share of
counted pixels (inside the ROI, over the temporal ROI) on which the raw masks agree,
and each side's CDnet figures of its raw masks. Needs the BGSLibrary plugin installed
(plugins/bgslibrary).

    python benchmarks/crosscheck_bgslibrary.py --dataset cdnet:/tmp/cdnet
"""

from __future__ import annotations

import argparse
from typing import Any

import cv2
import numpy as np

from spot_baselines.sigma_delta import SigmaDelta, SigmaDeltaConfig
from spot_baselines.vibe import Vibe, VibeConfig
from spot_bgslibrary import algorithms as alg
from spot_bgslibrary import stages as bgs
from spot_framework.datasets import open_dataset
from spot_framework.scoring.pixels import PixelCounts, count_pixels
from spot_framework.types import Motion

# BGSLibrary's ViBe matches colour by |dB| + |dG| + |dR| <= 4.5 x threshold; on three
# equal channels that is |d| <= 1.5 x threshold: its 20 is our radius 30.
PAIRS: list[tuple[str, Any, Any]] = [
    (
        "vibe: ours radius 30 / BGSLibrary threshold 20 (the same match on grey)",
        Vibe(VibeConfig(radius=30, warm_up=0)),
        bgs.Vibe(alg.VibeConfig(radius=20, warm_up=0)),
    ),
    (
        "vibe: both at their defaults (ours radius 20, BGSLibrary 20 = our 30)",
        Vibe(VibeConfig(warm_up=0)),
        bgs.Vibe(alg.VibeConfig(warm_up=0)),
    ),
    (
        "sigma-delta: both N 4, variance 2-255 (our defaults)",
        SigmaDelta(SigmaDeltaConfig(warm_up=0)),
        bgs.SigmaDelta(
            alg.SigmaDeltaConfig(amplification=4, min_variance=2, max_variance=255, warm_up=0)
        ),
    ),
    (
        "sigma-delta: both N 1, variance 15-255 (BGSLibrary's defaults)",
        SigmaDelta(SigmaDeltaConfig(amplification=1, v_min=15, v_max=255, warm_up=0)),
        bgs.SigmaDelta(alg.SigmaDeltaConfig(warm_up=0)),
    ),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dataset", required=True, help="a cdnet: dataset spec")
    args = parser.parse_args()
    motion = Motion.empty()
    for sequence in open_dataset(args.dataset).sequences():
        truth = sequence.pixel_truth
        print(f"\n## {sequence.category}/{sequence.name}\n")
        print("| pair | agreement | ours F | BGSLibrary F | ours Pr / Re | BGSLibrary Pr / Re |")
        print("| --- | --- | --- | --- | --- | --- |")
        for label, ours, theirs in PAIRS:
            ours.reset()
            theirs.reset()
            agree = counted = 0
            counts = [PixelCounts(), PixelCounts()]
            for frame in sequence.frames():
                grey = cv2.cvtColor(frame.image, cv2.COLOR_BGR2GRAY)
                masks = [
                    ours.apply(grey, motion).mask,
                    theirs.apply(grey, motion).mask,
                ]
                if not truth.scored(frame.index):
                    continue
                labels = truth.labels(frame.index)
                inside = labels != 170
                if truth.roi is not None:
                    inside &= truth.roi > 0
                agree += int(np.count_nonzero((masks[0] == masks[1]) & inside))
                counted += int(np.count_nonzero(inside))
                for side in (0, 1):
                    counts[side] += count_pixels(masks[side], labels, truth.roi)
            figures = [c.figures() for c in counts]
            print(
                f"| {label} | {agree / counted:.4f} | {figures[0]['f_measure']:.3f} | "
                f"{figures[1]['f_measure']:.3f} | {figures[0]['precision']:.3f} / "
                f"{figures[0]['re']:.3f} | {figures[1]['precision']:.3f} / "
                f"{figures[1]['re']:.3f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
