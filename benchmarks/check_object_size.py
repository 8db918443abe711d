"""How far ``object_size=auto`` lands from each video's ground truth, and what it costs.

Run:  .venv/bin/python benchmarks/check_object_size.py cdnet:/data/devset \
          "synthetic-family:split=select,seeds=2" [--markdown]

For every sequence: the estimate (:func:`spot_framework.datasets.size.estimate_size`,
which reads no ground truth) beside the ground truth's typical size, the median over
its boxes of the side of a square of the box's area, and their ratio; the estimate's
time beside the time of one pass of the ``mog2`` method over the whole sequence, run
side by side in this process (a fraction of a run: the project's methods are MOG2 or
slower). The summary gives, per dataset, the median and worst factor of error (the
larger of estimate/truth and truth/estimate) and the share within 25 % and within 2x.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings

import numpy as np

from spot_framework.bench import run_cell
from spot_framework.datasets import open_dataset
from spot_framework.datasets.size import estimate_size
from spot_framework.methods import load_method


def truth_size(sequence: object) -> float | None:
    """The ground truth's median box side (sqrt of width x height), px."""
    truth = getattr(sequence, "ground_truth", None)
    if truth is None or len(truth.xyxy) == 0:
        return None
    sides = np.sqrt(np.prod(truth.xyxy[:, 2:] - truth.xyxy[:, :2], axis=1))
    return float(np.median(sides))


def measure(spec: str, timing: bool) -> list[dict[str, object]]:
    rows: list[dict[str, object]] = []
    method = load_method("mog2")
    for sequence in open_dataset(spec).sequences():
        start = time.perf_counter()
        found = estimate_size(frame.image for frame in sequence.frames())
        spent = time.perf_counter() - start
        run = float("nan")
        if timing:
            start = time.perf_counter()
            run_cell(method, sequence, dataset=spec)
            run = time.perf_counter() - start
        truth = truth_size(sequence)
        factor = (
            max(found.size / truth, truth / found.size) if found.size and truth else float("nan")
        )
        rows.append(
            {
                "dataset": spec,
                "sequence": sequence.name,
                "estimate": found.size,
                "truth": truth,
                "factor": factor,
                "blobs": found.blobs,
                "seconds": spent,
                "of_run": spent / run if run == run else float("nan"),
                "frames": sequence.num_frames,
            }
        )
    return rows


def _number(value: object, digits: int = 1) -> str:
    return "none" if value is None or value != value else f"{float(value):.{digits}f}"


def table(rows: list[dict[str, object]]) -> str:
    lines = [
        "| dataset | sequence | estimate, px | truth, px | factor | blobs | s | of a mog2 run |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        lines.append(
            f"| {r['dataset']} | {r['sequence']} | {_number(r['estimate'])} | "
            f"{_number(r['truth'])} | {_number(r['factor'], 2)} | {r['blobs']} | "
            f"{_number(r['seconds'], 2)} | {_number(r['of_run'], 2)} |"
        )
    lines += ["", "| dataset | videos | sized | median factor | worst | within 25 % | within 2x |"]
    lines.append("| --- | --- | --- | --- | --- | --- | --- |")
    for spec in dict.fromkeys(str(r["dataset"]) for r in rows):
        mine = [r for r in rows if r["dataset"] == spec]
        factors = np.array([float(r["factor"]) for r in mine], float)  # type: ignore[arg-type]
        sized = factors[np.isfinite(factors)]
        if len(sized) == 0:
            lines.append(f"| {spec} | {len(mine)} | 0 | none | none | none | none |")
            continue
        lines.append(
            f"| {spec} | {len(mine)} | {len(sized)} | {np.median(sized):.2f} | "
            f"{sized.max():.2f} | {np.mean(sized <= 1.25):.0%} | {np.mean(sized <= 2):.0%} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("datasets", nargs="+", help="dataset specs with ground truth")
    parser.add_argument(
        "--no-timing", action="store_true", help="skip the side-by-side mog2 run (faster)"
    )
    args = parser.parse_args(argv)
    rows: list[dict[str, object]] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for spec in args.datasets:
            rows += measure(spec, not args.no_timing)
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
