"""Where a method's boxes sit relative to the objects, on the scene family.

Run:  .venv/bin/python benchmarks/bench_boxes.py --kinds viso-jitter+baboon-steady
      --methods spot,spot-plus,mog2+reg [--split select] [--seeds 1] [--frames 60]

For each sequence and method, over the pairs of a one-to-one greedy IoU matching per
frame (the ``final`` protocol's): the mean IoU, the share of pairs at IoU >= 0.5, the
median area ratio (box / ground truth), and, along each target's direction of motion
(frames where it moved more than 0.3 px), the median distance by which the box
reaches ahead of the target's front and behind its back (positive: beyond it). Also
the share of the background stage's raw foreground pixels, and of the final mask's,
that fall inside a ground-truth box.
"""

from __future__ import annotations

import argparse

import numpy as np

from spot_framework.datasets.scenes import FamilyDataset, FamilyOptions
from spot_framework.geometry import iou_matrix
from spot_framework.methods import load_method
from spot_framework.pipeline import Pipeline


def _extent(box: np.ndarray, direction: np.ndarray) -> tuple[float, float]:
    xs, ys = box[[0, 2]], box[[1, 3]]
    projected = [x * direction[0] + y * direction[1] for x in xs for y in ys]
    return min(projected), max(projected)


def measure(sequence, name: str) -> dict[str, float]:
    truth = sequence.ground_truth
    pipeline = Pipeline(load_method(name))
    ious, ratios, ahead, behind = [], [], [], []
    raw_in = raw_all = mask_in = mask_all = 0
    previous: dict[int, np.ndarray] = {}
    for result in pipeline.run(sequence.frames()):
        here = truth.frames == result.index
        boxes, ids = truth.xyxy[here], truth.ids[here]
        inside = np.zeros(result.mask.shape, bool)
        for x1, y1, x2, y2 in boxes.astype(int):
            inside[max(y1, 0) : y2 + 1, max(x1, 0) : x2 + 1] = True
        raw = result.foreground.mask
        raw_all += int(raw.sum())
        raw_in += int((raw & inside).sum())
        mask_all += int(result.mask.sum())
        mask_in += int((result.mask & inside).sum())
        detections = result.detections.xyxy
        if len(boxes) and len(detections):
            iou = iou_matrix(boxes, detections)
            rows, cols = np.nonzero(iou > 0)
            used_rows, used_cols = set(), set()
            for r, c in sorted(
                zip(rows.tolist(), cols.tolist(), strict=True), key=lambda rc: -iou[rc]
            ):
                if r in used_rows or c in used_cols:
                    continue
                used_rows.add(r)
                used_cols.add(c)
                ious.append(iou[r, c])
                area = np.prod(boxes[r, 2:] - boxes[r, :2])
                ratios.append(np.prod(detections[c, 2:] - detections[c, :2]) / max(area, 1e-9))
                if ids[r] in previous:
                    velocity = (boxes[r, :2] + boxes[r, 2:]) / 2 - previous[ids[r]]
                    speed = float(np.linalg.norm(velocity))
                    if speed > 0.3:
                        direction = velocity / speed
                        back, front = _extent(boxes[r], direction)
                        d_back, d_front = _extent(detections[c], direction)
                        ahead.append(d_front - front)
                        behind.append(back - d_back)
        for r in range(len(boxes)):
            previous[int(ids[r])] = (boxes[r, :2] + boxes[r, 2:]) / 2
    return {
        "iou": float(np.mean(ious)) if ious else 0.0,
        "iou50": float(np.mean(np.array(ious) >= 0.5)) if ious else 0.0,
        "area": float(np.median(ratios)) if ratios else 0.0,
        "ahead": float(np.median(ahead)) if ahead else 0.0,
        "behind": float(np.median(behind)) if behind else 0.0,
        "raw_in": raw_in / max(raw_all, 1),
        "mask_in": mask_in / max(mask_all, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kinds", default="viso-jitter+viso-dense+baboon-steady")
    parser.add_argument("--methods", default="spot,spot-plus,mog2+reg")
    parser.add_argument("--split", default="select", choices=["select", "report"])
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--frames", type=int, default=60)
    args = parser.parse_args()
    options = FamilyOptions(
        frames=args.frames, seeds=args.seeds, split=args.split, kinds=args.kinds
    )
    print(
        "| sequence | method | mean IoU | IoU >= 0.5 | area ratio | ahead, px | behind, px"
        " | raw foreground on targets | mask on targets |"
    )
    print("|" + " --- |" * 9)
    for sequence in FamilyDataset(options).sequences():
        for name in args.methods.split(";" if ";" in args.methods else ","):
            m = measure(sequence, name)
            print(
                f"| {sequence.name} | {name} | {m['iou']:.2f} | {m['iou50']:.2f}"
                f" | {m['area']:.2f} | {m['ahead']:+.1f} | {m['behind']:+.1f}"
                f" | {m['raw_in']:.2f} | {m['mask_in']:.2f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
