"""A finished tune's logged counts against one-by-one runs of some of its configurations.

Run:  .venv/bin/python benchmarks/check_tune_samples.py TUNE_DIR [--sample 3] [--seed 0]

Reads the tune's ``tune.json`` (method, dataset spec of each sequence, protocol) and
``samples.csv``; picks ``--sample`` logged configurations at random (seeded; with
``--detecting``, among those that detected something) and runs
each through the plain pipeline (``run_cell``, the scoring of ``spot-bench run``);
asserts that tp, fp and fn equal the logged ones, and prints the plain run's time beside
the tune's mean wall time per configuration (from the samples' ``seconds``, which for a
shared grid is its batch's time over its configurations). Use it on a ``--strategy
grid`` run to show that sharing work changed no count.
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np

from spot_framework.bench import run_cell
from spot_framework.datasets import open_dataset
from spot_framework.methods import load_method
from spot_framework.scoring.settings import Scoring


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tune", type=Path, help="a tune's output folder")
    parser.add_argument("--sample", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--detecting",
        action="store_true",
        help="sample only configurations that detected something (tp + fp > 0)",
    )
    args = parser.parse_args()
    manifest = json.loads((args.tune / "tune.json").read_text(encoding="utf-8"))
    method = load_method(manifest["method"])
    protocol = manifest.get("protocol", "final")
    with open(args.tune / "samples.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    keys = list(method.spec.space)
    rng = np.random.default_rng(args.seed)
    pool = [r for r in rows if int(r["tp"]) + int(r["fp"]) > 0] if args.detecting else rows
    picked = [pool[i] for i in rng.choice(len(pool), min(args.sample, len(pool)), replace=False)]
    specs = manifest["sequences"]
    sequences = {}
    for row in picked:
        name = row["sequence"]
        if name not in sequences:
            found = [s for s in open_dataset(specs[name]).sequences() if s.name == name]
            sequences[name] = found[0]
    print(f"{args.tune}: {len(rows)} samples of {method.name}; checking {len(picked)}")
    print("| configuration | logged tp / fp / fn | plain tp / fp / fn | plain s |")
    print("| --- | --- | --- | --- |")
    plain = []
    for row in picked:
        overrides = {}
        for key in keys:
            value = json.loads(row[key])
            overrides[key] = value
        start = time.perf_counter()
        result = run_cell(
            method.with_overrides(overrides),
            sequences[row["sequence"]],
            dataset="check",
            scoring=Scoring(protocol, manifest.get("max_size")),
        )
        plain.append(time.perf_counter() - start)
        logged = (int(row["tp"]), int(row["fp"]), int(row["fn"]))
        ours = (result.scores["tp"], result.scores["fp"], result.scores["fn"])
        shown = ", ".join(f"{k.split('.')[-1]} {v}" for k, v in overrides.items())
        print(f"| {shown} | {' / '.join(map(str, logged))} | {' / '.join(map(str, ours))} "
              f"| {plain[-1]:.1f} |")  # fmt: skip
        assert ours == logged, f"{shown}: logged {logged}, plain run {ours}"
    mean_logged = float(np.mean([float(r["seconds"]) for r in rows]))
    print(
        f"counts identical; plain run {np.mean(plain):.2f} s per configuration, the tune's "
        f"logged {mean_logged:.3f} s per configuration ({np.mean(plain) / mean_logged:.1f}x)"
    )


if __name__ == "__main__":
    main()
