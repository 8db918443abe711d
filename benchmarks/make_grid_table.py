"""A design-space table for bench_dse.py from a grid tune's samples.csv.

Run:  .venv/bin/spot-bench tune --method spot --strategy grid --jobs 2 \\
          -d "synthetic-viso:frames=120,size=512,seed=1" --out DIR
      .venv/bin/python benchmarks/make_grid_table.py DIR/samples.csv OUT.csv

Keeps one sequence's rows, in the order of the method's grid: each knob as
``knob_<field>`` (``preprocessor.kp`` becomes ``knob_kp``), then precision, recall
(6 significant digits) and the counts they come from (tp, fp, fn).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

OBJECTIVES = ("precision", "recall", "tp", "fp", "fn")
NOT_KNOBS = {"key", "sequence", "f1", "seconds", *OBJECTIVES}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("samples", type=Path, help="a grid tune's samples.csv")
    parser.add_argument("out", type=Path)
    parser.add_argument("--sequence", default=None, help="which sequence (default: the only one)")
    args = parser.parse_args()
    samples = pd.read_csv(args.samples)
    names = samples["sequence"].unique()
    if args.sequence is None and len(names) > 1:
        parser.error(f"{args.samples} holds {len(names)} sequences; pick one with --sequence")
    rows = samples[samples["sequence"] == (args.sequence or names[0])]
    knobs = [c for c in rows.columns if c not in NOT_KNOBS]
    short = [f"knob_{c.rpartition('.')[2]}" for c in knobs]
    if len(set(short)) != len(short):
        parser.error(f"two knobs share a field name: {knobs}")
    table = rows[knobs].set_axis(short, axis=1).sort_values(short, kind="stable")
    for name in OBJECTIVES:
        table[name] = rows[name]
    table.to_csv(args.out, index=False, float_format="%.6g")
    print(f"{args.out}: {len(table)} configurations, knobs {short}")


if __name__ == "__main__":
    main()
