"""Scoring's memory and time against the length of the sequence, and against TrackEval.

Run:  .venv/bin/python benchmarks/bench_scoring.py [--lengths 100,200,300,600]
      [--size 512] [--method fd] [--trackeval-python /tmp/te/bin/python]

1. For each length, ``spot-bench run --methods M --datasets synthetic-viso:frames=N,
   size=S`` in a fresh process: its peak resident memory (the process's own
   ``ru_maxrss``, through ``/usr/bin/time``-like accounting of the child) and wall
   time, with the number of predicted boxes and track ids it wrote, frame cache off;
   then the same run with the frame cache at its default (a single cell: nothing
   should be kept). Linear means the peak grows no faster than the boxes.
2. On the files of ``--evaluate-at`` frames (ground truth written by ``spot-bench dataset make``,
   predictions the run's tracks), ``spot-bench evaluate`` and TrackEval 1.3.0's HOTA,
   CLEAR and Identity (``eval_sequence`` on its own data dict, as
   ``tests/data/hota/make_golden.py`` builds it), each in a fresh process, alternated
   three times; peak memory and wall time of each. TrackEval runs in the throwaway
   environment given by ``--trackeval-python`` (it depends on ``opencv-python``, which
   must never enter the project's own): ``python3 -m venv /tmp/te &&
   /tmp/te/bin/pip install trackeval==1.3.0``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
BIN = Path(sys.executable).parent

TRACKEVAL_DRIVER = r"""
import sys, numpy as np
from trackeval.datasets._base_dataset import _BaseDataset
from trackeval.metrics import CLEAR, HOTA, Identity

def load(path, gt):
    rows = np.loadtxt(path, delimiter=",", ndmin=2)
    return rows[rows[:, 6] != 0] if gt else rows

gt, pred = load(sys.argv[1], True), load(sys.argv[2], False)
frames = int(max(gt[:, 0].max(), pred[:, 0].max()))
gt_ids = {v: i for i, v in enumerate(np.unique(gt[:, 1]))}
tr_ids = {v: i for i, v in enumerate(np.unique(pred[:, 1]))}
data = {"num_timesteps": frames, "num_gt_ids": len(gt_ids), "num_tracker_ids": len(tr_ids),
        "gt_ids": [], "tracker_ids": [], "similarity_scores": [],
        "num_gt_dets": len(gt), "num_tracker_dets": len(pred)}
for t in range(1, frames + 1):
    g, p = gt[gt[:, 0] == t], pred[pred[:, 0] == t]
    data["gt_ids"].append(np.array([gt_ids[v] for v in g[:, 1]], dtype=int))
    data["tracker_ids"].append(np.array([tr_ids[v] for v in p[:, 1]], dtype=int))
    data["similarity_scores"].append(
        _BaseDataset._calculate_box_ious(g[:, 2:6], p[:, 2:6], box_format="xywh"))
hota = HOTA().eval_sequence(data)
clear = CLEAR({"THRESHOLD": 0.5, "PRINT_CONFIG": False}).eval_sequence(data)
identity = Identity({"THRESHOLD": 0.5, "PRINT_CONFIG": False}).eval_sequence(data)
print(float(np.mean(hota["HOTA"])), float(clear["MOTA"]), float(identity["IDF1"]))
"""


def measured(command: list[str], env: dict[str, str] | None = None) -> tuple[float, float, str]:
    """Wall seconds, peak resident MB of this child alone (``wait4``), its stdout."""
    start = time.perf_counter()
    child = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env
    )
    assert child.stdout is not None
    output = child.stdout.read()
    _, status, usage = os.wait4(child.pid, 0)
    seconds = time.perf_counter() - start
    child.returncode = os.waitstatus_to_exitcode(status)  # reaped here, not by Popen
    if child.returncode != 0:
        raise SystemExit(f"{' '.join(command[:3])} ... exited {child.returncode}")
    return seconds, usage.ru_maxrss / 1024, output


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lengths", default="100,200,300,600")
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--method", default="fd")
    parser.add_argument("--evaluate-at", type=int, default=300, help="length scored by both")
    parser.add_argument("--trackeval-python", default=None)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    lengths = [int(n) for n in args.lengths.split(",")]
    work = Path(tempfile.mkdtemp(prefix="bench-scoring-"))
    env = {**os.environ, "SPOT_FRAMEWORK_FRAME_CACHE_MB": "0"}
    cached = {k: v for k, v in os.environ.items() if k != "SPOT_FRAMEWORK_FRAME_CACHE_MB"}
    print(f"## run + score of {args.method}, synthetic-viso size {args.size}\n")
    print("| frames | boxes | track ids | wall s | peak MB | peak MB per 1,000 boxes "
          "| peak MB, frame cache on |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- |")
    tracks = {}
    for frames in sorted(lengths):
        spec = f"synthetic-viso:frames={frames},size={args.size}"
        out = work / f"run-{frames}"
        seconds, peak, _ = measured(
            [str(BIN / "spot-bench"), "run", "--methods", args.method, "--datasets", spec,
             "--out", str(out), "--json"],
            env=env,
        )  # fmt: skip
        (cell,) = json.loads((out / "results.json").read_text())["cells"]
        path = out / cell["tracks"]
        rows = [line.split(",") for line in path.read_text().splitlines()]
        ids = len({r[1] for r in rows})
        tracks[frames] = (spec, path)
        # the same single-cell run with the frame cache at its default: nothing replays
        # the sequence, so nothing should be kept
        _, peak_cached, _ = measured(
            [str(BIN / "spot-bench"), "run", "--methods", args.method, "--datasets", spec,
             "--out", str(work / f"cached-{frames}"), "--json"],
            env=cached,
        )  # fmt: skip
        print(f"| {frames} | {len(rows):,} | {ids:,} | {seconds:.1f} | {peak:.0f} | "
              f"{1000 * peak / max(1, len(rows)):.1f} | {peak_cached:.0f} |")  # fmt: skip
    longest = args.evaluate_at if args.evaluate_at in tracks else max(lengths)
    spec, predictions = tracks[longest]
    truth = work / "truth"
    subprocess.run(
        [str(BIN / "spot-bench"), "dataset", "make", spec.replace("synthetic-", ""),
         "--out", str(truth)],
        check=True, capture_output=True,
    )  # fmt: skip
    gt = truth / "gt" / "gt.txt"
    print(f"\n## evaluate against TrackEval on the {longest}-frame files\n")
    print("| scorer | try | wall s | peak MB | HOTA | MOTA | IDF1 |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for attempt in range(1, args.repeats + 1):
        seconds, peak, text = measured(
            [str(BIN / "spot-bench"), "evaluate", "--gt", str(gt), "--pred", str(predictions),
             "--mot-threshold", "0.5", "--json"]
        )  # fmt: skip
        combined = json.loads(text)["combined"]
        figures = " | ".join(f"{combined[k]:.6f}" for k in ("hota", "mota", "idf1"))
        print(f"| spot-bench evaluate | {attempt} | {seconds:.2f} | {peak:.0f} | {figures} |")
        if args.trackeval_python:
            seconds, peak, text = measured(
                [args.trackeval_python, "-c", TRACKEVAL_DRIVER, str(gt), str(predictions)]
            )
            hota, mota, idf1 = (float(v) for v in text.split())
            print(f"| TrackEval 1.3.0 | {attempt} | {seconds:.2f} | {peak:.0f} | "
                  f"{hota:.6f} | {mota:.6f} | {idf1:.6f} |")  # fmt: skip
    print(f"\n(files kept in {work})")


if __name__ == "__main__":
    main()
