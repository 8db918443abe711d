"""Explorers on a real design space with a known Pareto front: ADRS against the budget.

Run:  .venv/bin/python benchmarks/bench_dse.py [--seeds 10] [--strategies random,sherlock]
      [--surrogate rbf+rf] [--transform rank] [--kappa 2] [--schedule exploit,spread,...]
      [--initial N] [--batch B] [--margin M] [--first-seed 0] [--curves FILE]
      [--encoding log|level] [--fractions 0.02,0.05,0.1,0.2] [--per-point]
      [--against EARLIER_CURVES.csv [--target 0.04]]
      .venv/bin/python benchmarks/bench_dse.py --overhead-on spot --seeds 40

Without options, sherlock runs with the explorer's defaults (those of spot-bench tune).

Data: benchmarks/data/slambench_orbslam2.csv (Sherlock's SLAMBench table, CC-BY-4.0):
1,224 ORB-SLAM2 configurations, six knobs, objectives time and error (both
minimised). The exact front is that of all 1,224 rows. For each seed, one run up to
the largest budget; ADRS is read after 2, 5, 10 and 20 % of the space (the explorer
does not know the budget, so a prefix of a run is a run with a smaller budget). One
exception: below 56 samples sherlock's initial design shrinks to a quarter of the
budget, so a budget that small gets its own run, as `spot-bench tune --budget 2%`
would make it (before 2026-12-15 the 2 % figure was read from the longer run, with 14
initial points).
Reported: the median over seeds, with its 95 % bootstrap interval (the seeds resampled;
from 5 seeds up), and the explorer's own time per sample.

Another table: ``--table FILE --minimise A,B`` (or ``--maximise``, or one of each;
knob columns ``knob_*``), e.g. ``benchmarks/data/spot_grid_viso512.csv``
(Spot's whole Table 3.1 space on one synthetic sequence, ``--maximise
precision,recall``). ``--budgets 24,61`` reads ADRS after so many samples instead
of fractions of the space.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from spot_framework.tuning.explorers import initial_size, random_search, sherlock
from spot_framework.tuning.pareto import adrs, pareto_mask, reference_distances
from spot_framework.tuning.settings import SherlockOptions

DATA = Path(__file__).parent / "data" / "slambench_orbslam2.csv"
FRACTIONS = (0.02, 0.05, 0.10, 0.20)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=0, help="seeds first..first+seeds-1")
    parser.add_argument("--curves", default=None, help="also write each seed's ADRS to this CSV")
    parser.add_argument("--strategies", default="random,sherlock")
    parser.add_argument(
        "--surrogate",
        default=None,
        help="sherlock: rbf+rf (default), auto, rf, rbf, gp, ...; "
        "or one per objective, in their order: rbf,rbf+rf",
    )
    parser.add_argument("--schedule", default=None, help="comma-separated sherlock actions")
    parser.add_argument("--initial", type=int, default=None)
    parser.add_argument(
        "--pool", type=int, default=None, help="sherlock: candidates predicted per step"
    )
    parser.add_argument("--batch", type=int, default=None, help="sherlock: proposals per step")
    parser.add_argument(
        "--margin", type=float, default=None, help="sherlock: hypervolume bound past the worst"
    )
    parser.add_argument("--transform", default=None, help="sherlock: scale or rank")
    parser.add_argument("--kappa", type=float, default=None, help="sherlock: optimism")
    parser.add_argument(
        "--fractions",
        default=",".join(str(f) for f in FRACTIONS),
        help="budgets at which ADRS is read, as fractions of the space (the run stops at the last)",
    )
    parser.add_argument(
        "--budgets",
        default=None,
        help="budgets at which ADRS is read, as sample counts (instead of --fractions)",
    )
    parser.add_argument(
        "--per-point",
        action="store_true",
        help="also print each exact front point's distance to the runs' fronts (mean over seeds)",
    )
    parser.add_argument("--table", type=Path, default=DATA, help="a CSV of knob_* columns")
    parser.add_argument("--minimise", default="", help="objective columns to minimise")
    parser.add_argument("--maximise", default="", help="objective columns to maximise")
    parser.add_argument(
        "--encoding",
        default="log",
        choices=("log", "level"),
        help="knob features: log values, or each value's index among its knob's levels",
    )
    parser.add_argument(
        "--overhead-on",
        default=None,
        metavar="METHOD",
        help="instead: the explorer's own seconds per sample on METHOD's [space] "
        "(a synthetic lookup objective, so only the explorer is timed)",
    )
    parser.add_argument(
        "--against",
        default=None,
        help="earlier --curves files (comma-separated): seed by seed, on how many seeds "
        "this run is better or worse than them (same strategy, seeds in both)",
    )
    parser.add_argument(
        "--target",
        type=float,
        default=None,
        help="with --against: also count the seeds whose ADRS is at most this",
    )
    args = parser.parse_args()
    if args.seeds < 1:
        parser.error(f"--seeds must be at least 1, got {args.seeds}")
    if args.overhead_on:
        overhead_on(args.overhead_on, args.seeds)
        return
    table = pd.read_csv(args.table)
    knobs = [c for c in table.columns if c.startswith("knob_")]
    raw = table[knobs].to_numpy(np.float64)
    if args.encoding == "level":
        levels = [np.unique(column, return_inverse=True)[1] for column in raw.T]
        features = np.stack(levels, axis=1).astype(np.float64)
    else:
        features = np.log(raw)
    objectives = {name: "min" for name in args.minimise.split(",") if name}
    objectives |= {name: "max" for name in args.maximise.split(",") if name}
    if not objectives:
        objectives = {"time": "min", "error": "min"}  # SLAMBench's
    missing = [name for name in objectives if name not in table.columns]
    if missing or not knobs:
        parser.error(
            f"{args.table}: no knob_* columns"
            if not knobs
            else f"{args.table}: no column {', '.join(missing)} (its columns: "
            f"{', '.join(table.columns)}); name the objectives with --minimise/--maximise"
        )
    values = table[list(objectives)].to_numpy(np.float64)
    directions = list(objectives.values())
    reference = np.unique(values[pareto_mask(values, directions)], axis=0)  # a set
    if args.budgets:
        budgets = [int(b) for b in args.budgets.split(",")]
        columns = [f"adrs_{b}" for b in budgets]
        headings = [f"ADRS at {b}" for b in budgets]
    else:
        fractions = [float(f) for f in args.fractions.split(",")]
        budgets = [int(round(f * len(table))) for f in fractions]
        columns = [f"adrs_{f * 100:.0f}pct" for f in fractions]
        headings = [f"ADRS at {f:.0%}" for f in fractions]
    print(
        f"{args.table.name}: {len(table)} configurations, objectives {objectives}, "
        f"exact front {len(reference)} points; budgets {budgets}"
    )
    print("| strategy | " + " | ".join(headings) + " | explorer ms per sample |")
    print("|" + " --- |" * (len(budgets) + 2))
    extra: dict[str, Any] = {}
    for name in ("initial", "batch", "margin", "transform", "kappa", "surrogate", "pool"):
        if getattr(args, name) is not None:
            extra[name] = getattr(args, name)
    if args.schedule:
        extra["schedule"] = tuple(args.schedule.split(","))
    if args.surrogate and "," in args.surrogate:  # one per objective, in their order
        extra["surrogate"] = tuple(args.surrogate.split(","))
    # a run's prefix is a run with a smaller budget, except that a budget under 56
    # shrinks the initial design: one run per initial size, up to its largest budget
    for strategy in args.strategies.split(","):
        initials = [0 if strategy == "random" else args.initial or initial_size(b) for b in budgets]
        curves, overheads, missed = [], [], []
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            runs: dict[int, Any] = {}
            for size in sorted(set(initials)):
                longest = max(b for b, i in zip(budgets, initials, strict=True) if i == size)
                start = time.perf_counter()
                if strategy == "random":
                    runs[size] = random_search(features, lambda i: values[i], longest, seed=seed)
                else:
                    options = {"initial": size, **extra}
                    runs[size] = sherlock(
                        features,
                        lambda i: values[i],
                        directions,
                        longest,
                        SherlockOptions(seed=seed, **options),
                    )
                if longest == budgets[-1]:
                    overheads.append((time.perf_counter() - start) / longest)
            curve, distances = [], []
            for budget, size in zip(budgets, initials, strict=True):
                prefix = runs[size].array()[:budget]
                found = prefix[pareto_mask(prefix, directions)]
                curve.append(adrs(reference, found, directions))
                distances.append(reference_distances(reference, found, directions))
            curves.append(curve)
            missed.append(distances)
        if args.curves:
            if not Path(args.curves).is_file():
                header = ["strategy", "seed", *columns]
                Path(args.curves).write_text(",".join(header) + "\n", encoding="utf-8")
            with open(args.curves, "a", encoding="utf-8") as handle:
                for seed, curve in zip(
                    range(args.first_seed, args.first_seed + args.seeds), curves, strict=True
                ):
                    handle.write(
                        ",".join([strategy, str(seed), *(f"{v:.6g}" for v in curve)]) + "\n"
                    )
        medians = np.median(np.array(curves), axis=0)
        settings = [args.surrogate or "default surrogate", args.transform or "default transform"]
        label = strategy if strategy == "random" else f"{strategy} ({', '.join(settings)})"
        print(
            f"| {label} | "
            + " | ".join(f"{m:.4f}" for m in medians)
            + f" | {statistics.median(overheads) * 1e3:.1f} |",
            flush=True,
        )
        if len(curves) >= 5:  # how far the median could move with other seeds
            intervals = median_interval(np.array(curves))
            print(
                "|   (95 % interval of the median, bootstrap over the seeds) | "
                + " | ".join(f"{low:.4f}-{high:.4f}" for low, high in intervals)
                + " | |"
            )
        if args.against:
            compare(
                args.against,
                strategy,
                range(args.first_seed, args.first_seed + args.seeds),
                columns,
                headings,
                np.array(curves),
                args.target,
            )
        if args.per_point:  # which front points the runs miss, in order of the first objective
            order = np.argsort(reference[:, 0])
            mean = np.mean(np.array(missed), axis=0)  # (budgets, reference points)
            first = list(objectives)[0]
            print(f"  {strategy}: mean distance of each exact front point, by {first}")
            for heading, row in zip(headings, mean, strict=True):
                print(f"    {heading}: " + " ".join(f"{d:.3f}" for d in row[order]))


def median_interval(
    curves: np.ndarray, resamples: int = 10_000, level: float = 0.95
) -> list[tuple[float, float]]:
    """For each budget (column), the percentile bootstrap interval of the median over
    the seeds (rows): the seeds resampled with replacement ``resamples`` times, with a
    fixed generator so that the same curves give the same interval."""
    rng = np.random.default_rng(0)
    draws = rng.integers(len(curves), size=(resamples, len(curves)))
    medians = np.median(curves[draws], axis=1)  # (resamples, budgets)
    tail = (1 - level) / 2 * 100
    low, high = np.percentile(medians, [tail, 100 - tail], axis=0)
    return [(float(a), float(b)) for a, b in zip(low, high, strict=True)]


def compare(
    paths: str,
    strategy: str,
    seeds: range,
    columns: list[str],
    headings: list[str],
    curves: np.ndarray,
    target: float | None,
) -> None:
    """Seed by seed against the same strategy's curves in an earlier ``--curves`` file:
    on how many seeds this run is better, worse, the same (seeds in both only). The
    median of 20 seeds moves by about 0.007 at 5 % on SLAMBench from one block of
    seeds to the next; a count like 28 of 40 is what a real gain looks like, and
    even that must hold on seeds it was not chosen on."""
    files = [Path(p) for p in paths.split(",") if p]
    name = ", ".join(f.name for f in files)
    earlier = pd.concat([pd.read_csv(f) for f in files])
    earlier = earlier[earlier["strategy"] == strategy].drop_duplicates("seed", keep="last")
    earlier = earlier.set_index("seed")
    common = [seed for seed in seeds if seed in earlier.index]
    if not common:
        print(f"  against {name}: no {strategy} curve for seeds {seeds.start}-{seeds.stop - 1}")
        return
    rows = [list(seeds).index(seed) for seed in common]
    print(f"  against {name}, {len(common)} seeds in both ({strategy}):")
    for j, (column, heading) in enumerate(zip(columns, headings, strict=True)):
        if column not in earlier.columns:
            print(f"    {heading}: not in {name}")
            continue
        now, then = curves[rows, j], earlier.loc[common, column].to_numpy(np.float64)
        same = np.isclose(now, then, rtol=1e-5, atol=1e-9)  # the files keep 6 digits
        line = (
            f"    {heading}: median {np.median(now):.4f} against {np.median(then):.4f}; "
            f"better on {int((~same & (now < then)).sum())}, worse on "
            f"{int((~same & (now > then)).sum())}, the same on {int(same.sum())}"
        )
        if target is not None:
            line += (
                f"; at most {target:g}: {int((now <= target).sum())} against "
                f"{int((then <= target).sum())}"
            )
        print(line)


def overhead_on(method_name: str, samples: int) -> None:
    """Sherlock's own time per sample over a method's whole space (no real objective)."""
    from spot_framework.methods import load_method, space_grid
    from spot_framework.tuning.explorers import knob_features

    method = load_method(method_name)
    if "thesis" in method.spec.spaces:  # spot: Table 3.1, the space these figures are of
        method = method.with_space("thesis")
    features = knob_features(space_grid(method), list(method.spec.space))
    rng = np.random.default_rng(0)
    scaled = (features - features.min(0)) / np.maximum(np.ptp(features, 0), 1e-12)
    weights = rng.random((features.shape[1], 2))
    precision = 1 / (1 + np.exp(-(scaled @ weights[:, 0] - scaled @ weights[:, 1])))
    recall = np.clip(1 - 0.8 * precision + 0.1 * rng.random(len(features)), 0, 1)
    count = max(samples, 20)
    start = time.perf_counter()
    sherlock(
        features,
        lambda i: [precision[i], recall[i]],
        ["max", "max"],
        count,
        SherlockOptions(seed=0),
    )
    seconds = (time.perf_counter() - start) / count
    print(
        f"sherlock on {method_name}'s space ({len(features)} candidates): "
        f"{seconds:.3f} s per sample over {count} samples"
    )


if __name__ == "__main__":
    main()
