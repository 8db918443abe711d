"""Our CDnet pixel counts against CDnet's own evaluation code, on the same masks.

Writes a method's final masks for every frame of every video of a ``cdnet:`` dataset
in CDnet's results layout (``OUT/<category>/<video>/bin000001.png``), scores them with
``spot-bench evaluate``'s code, runs CDnet's comparator (built by hand from its
evaluation code, e.g. ``Comparator.cpp``, ``VideoFolder.cpp`` and
``mainComparator.cpp`` of the ``CD2014_process_results`` code, linked with OpenCV) on
each video, and asserts the counts are equal.

    python benchmarks/check_cdnet_counts.py --dataset cdnet:/tmp/cdnet --method mog2 \\
        --comparator /tmp/cdnet-eval/comparator --out /tmp/cdnet-masks
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

from spot_framework import load_method, run_method
from spot_framework.datasets import open_dataset
from spot_framework.evaluation.masks import evaluate_masks


def write_masks(spec: str, method_name: str, out: Path) -> None:
    method = load_method(method_name)
    for sequence in open_dataset(spec).sequences():
        folder = out / sequence.category / sequence.name
        folder.mkdir(parents=True, exist_ok=True)
        for result in run_method(method, sequence.frames()):
            mask = np.where(result.mask, 255, 0).astype(np.uint8)
            cv2.imwrite(str(folder / f"bin{result.index + 1:06d}.png"), mask)


def cdnet_counts(comparator: Path, video: Path, masks: Path) -> tuple[int, ...]:
    """CDnet's comparator on one video: its ``cm: TP FP FN TN SHADOW`` line."""
    stats = masks / "stats.txt"
    stats.unlink(missing_ok=True)
    subprocess.run([str(comparator), f"{video}/", f"{masks}/"], check=True, capture_output=True)
    line = stats.read_text().strip().splitlines()[-1]
    return tuple(int(v) for v in line.removeprefix("cm:").split())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dataset", required=True)
    parser.add_argument("--method", default="mog2")
    parser.add_argument("--comparator", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True)
    options = parser.parse_args()
    write_masks(options.dataset, options.method, options.out)
    ours = evaluate_masks(options.dataset, options.out)["videos"]
    for sequence in open_dataset(options.dataset).sequences():
        masks = options.out / sequence.category / sequence.name
        theirs = cdnet_counts(options.comparator, sequence.folder, masks)
        row = ours[sequence.name]
        mine = tuple(row[k] for k in ("tp", "fp", "fn", "tn", "shadow_errors"))
        print(f"{sequence.category}/{sequence.name}: ours {mine}, CDnet's {theirs}")
        assert mine == theirs, f"{sequence.name}: ours {mine} != CDnet's {theirs}"
    print("every video's counts equal CDnet's comparator's")
    return 0


if __name__ == "__main__":
    sys.exit(main())
