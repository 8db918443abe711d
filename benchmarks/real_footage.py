"""The leaderboard of every method on the real development set, from finished runs.

Run every method at its defaults on the development set (docs/datasets.md, "The real
development set"), in one run or several (runs resume, and the slow methods may be
filled in later), then write the leaderboard::

    spot-bench run --methods spot,spot-plus,... --datasets cdnet:/data/devset \\
        --jobs 2 --out runs/real
    python benchmarks/real_footage.py --devset /data/devset runs/real [runs/bgs ...] \\
        --out benchmarks/results/real-footage.md

It rewrites the part of ``--out`` between its two ``leaderboard`` markers (the rest
of the page is kept): the overall table (pixel F and object F1 as the mean of the
categories' means, CDnet's convention; each category's; frames per second at one
thread), then pixel F and object F1 per video, and the published GMM and MBS rows
(changedetection.net's counts, turned into figures by the project's own code).
A method missing a video is shown with ``-`` there, and its means are left out
rather than taken over fewer videos; a pixel F undefined because the method marked
no pixel (a video shorter than its warm-up) counts as 0.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from collections import defaultdict
from importlib import resources
from pathlib import Path
from statistics import mean
from typing import Any

from spot_framework.scoring.pixels import PixelCounts

BEGIN, END = "<!-- leaderboard:begin -->", "<!-- leaderboard:end -->"
CATEGORY_ORDER = ("baseline", "cameraJitter", "dynamicBackground", "sbi2015")
SHORT = {"baseline": "base", "cameraJitter": "jitter", "dynamicBackground": "dynBg"}


def read_cells(runs: list[Path]) -> dict[tuple[str, str], dict[str, Any]]:
    """Every finished cell of the runs' ``results.json`` (a run's own cells, not the
    older ones its ``cells/`` may still hold), by (method, sequence); a later run's
    cell replaces an earlier one's. A run that was interrupted is read too: its
    results.json holds the cells that finished."""
    cells: dict[tuple[str, str], dict[str, Any]] = {}
    for run in runs:
        path = run / "results.json"
        if not path.is_file():
            raise SystemExit(f"{run}: no results.json (not a spot-bench run, or not begun)")
        for cell in json.loads(path.read_text(encoding="utf-8"))["cells"]:
            if cell.get("status") == "ok":
                cells[(cell["method"], cell["sequence"])] = cell
    return cells


def read_manifest(devset: Path) -> list[dict[str, Any]]:
    path = devset / "MANIFEST.json"
    if not path.is_file():
        raise SystemExit(f"{path}: no manifest (build the set with make_dev_set.py)")
    rows: list[dict[str, Any]] = json.loads(path.read_text(encoding="utf-8"))
    return rows


def published() -> dict[str, dict[str, PixelCounts]]:
    """changedetection.net's published counts, by method and video."""
    text = (
        resources.files("spot_framework")
        .joinpath("data/reference/cdnet2014_published_counts.csv")
        .read_text(encoding="utf-8")
    )
    lines = [line for line in text.splitlines() if line and not line.startswith("#")]
    table: dict[str, dict[str, PixelCounts]] = defaultdict(dict)
    for row in csv.DictReader(lines):
        table[row["method"]][row["video"]] = PixelCounts(
            int(row["tp"]), int(row["fp"]), int(row["fn"]), int(row["tn"]),
            int(row["shadow_errors"]),
        )  # fmt: skip
    return table


def _pixel_f(cell: dict[str, Any] | None) -> float | None:
    """A finished cell's pixel F-measure; 0 where it is undefined because the method
    marked no pixel at all (precision 0/0: a video shorter than its warm-up, such as
    SBI2015's 6-frame Toscana), as a method that finds nothing scores."""
    if cell is None:
        return None
    value = cell.get("pixel_f")
    pixels = cell.get("counts", {}).get("pixels", {})
    if value is None and pixels.get("tp", 0) + pixels.get("fp", 0) == 0:
        return 0.0
    return None if value is None else float(value)


def _f(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def _category_means(
    values: dict[str, float | None], videos: list[dict[str, Any]]
) -> dict[str, float | None]:
    by_category: dict[str, list[float | None]] = defaultdict(list)
    for video in videos:
        by_category[video["category"]].append(values.get(video["video"]))
    return {
        category: None if any(v is None for v in got) else mean(v for v in got if v is not None)
        for category, got in by_category.items()
    }


def _overall(means: dict[str, float | None]) -> float | None:
    got = list(means.values())
    return None if any(v is None for v in got) else mean(v for v in got if v is not None)


def timing(runs: list[Path]) -> dict[str, float]:
    """Each method's frames per second in the timing runs (frames over the stages'
    seconds, summed over its cells)."""
    frames: dict[str, float] = defaultdict(float)
    seconds: dict[str, float] = defaultdict(float)
    for cell in read_cells(runs).values():
        frames[cell["method"]] += float(cell["frames"])
        seconds[cell["method"]] += float(cell["seconds"])
    return {m: frames[m] / seconds[m] for m in frames if seconds[m] > 0}


def leaderboard(
    cells: dict[tuple[str, str], dict[str, Any]],
    videos: list[dict[str, Any]],
    commit: str,
    speed: dict[str, float] | None = None,
    speed_label: str = "",
) -> str:
    methods = sorted({method for method, _ in cells})
    categories = [c for c in CATEGORY_ORDER if any(v["category"] == c for v in videos)]
    rows = []
    for method in methods:
        pixel = {v["video"]: _pixel_f(cells.get((method, v["video"]))) for v in videos}
        f1 = {v["video"]: cells.get((method, v["video"]), {}).get("f1") for v in videos}
        done = [cells[(method, v["video"])] for v in videos if (method, v["video"]) in cells]
        frames = sum(int(c["frames"]) for c in done)
        seconds = sum(float(c["seconds"]) for c in done)
        pixel_means, f1_means = _category_means(pixel, videos), _category_means(f1, videos)
        rows.append(
            {
                "method": method,
                "pixel": pixel,
                "f1": f1,
                "pixel_means": pixel_means,
                "f1_means": f1_means,
                "pixel_overall": _overall(pixel_means),
                "f1_overall": _overall(f1_means),
                "fps": (speed or {}).get(method)
                if speed is not None
                else (frames / seconds if seconds else None),
                "videos": len(done),
            }
        )
    rows.sort(key=lambda r: (r["f1_overall"] is None, -(r["f1_overall"] or 0.0)))
    lines = [
        BEGIN,
        "",
        f"Measured at {commit}, every method at its defaults (`final` protocol, CDnet's",
        "pixel measures of the final mask), on the 17 videos of the development set:",
        f"{len(methods)} methods. Overall is the mean of the categories' means (CDnet's",
        "convention); fps is "
        + (
            speed_label
            or "the frames of the videos run over their seconds (the sum of the stages' "
            "time, one OpenCV thread a cell: `--jobs 2`)"
        )
        + ". A pixel F undefined",
        "because a method marked no pixel (Toscana's 6 frames, within a 10-frame warm-up)",
        "counts as 0. Regenerate with",
        "`python benchmarks/real_footage.py --devset DEVSET RUN [RUN ...] --out THIS_FILE`.",
        "",
        "### Overall, by object F1",
        "",
        "| method | object F1 | pixel F | "
        + " | ".join(f"F1 {SHORT.get(c, c)} | F {SHORT.get(c, c)}" for c in categories)
        + " | fps | videos |",
        "| --- " * (4 + 2 * len(categories) + 1) + "|",
    ]
    for row in rows:
        cells_text = " | ".join(
            f"{_f(row['f1_means'][c])} | {_f(row['pixel_means'][c])}" for c in categories
        )
        fps = "-" if row["fps"] is None else f"{row['fps']:.0f}"
        lines.append(
            f"| {row['method']} | {_f(row['f1_overall'])} | {_f(row['pixel_overall'])} | "
            f"{cells_text} | {fps} | {row['videos']} |"
        )
    for key, title in (("f1", "Object F1 per video"), ("pixel", "Pixel F per video")):
        lines += [
            "",
            f"### {title}",
            "",
            "| method | " + " | ".join(v["video"] for v in videos) + " |",
            "| --- " * (len(videos) + 1) + "|",
        ]
        for row in rows:
            values = " | ".join(_f(row[key][v["video"]]) for v in videos)
            lines.append(f"| {row['method']} | {values} |")
    lines += compensation(cells, videos)
    reference = published()
    shown = [v["video"] for v in videos if any(v["video"] in t for t in reference.values())]
    if shown:
        lines += [
            "",
            "### Published CDnet 2014 rows (pixel F)",
            "",
            "changedetection.net's counts for the whole temporal ROI, as figures by the",
            "project's own code (`spot_framework/data/reference/`). fall's published",
            "counts cover its ROI 1000-4000; the development set's copy holds frames",
            "1-1,600, so its figures here are over 1000-1600.",
            "",
            "| method | " + " | ".join(shown) + " |",
            "| --- " * (len(shown) + 1) + "|",
        ]
        for method, table in sorted(reference.items()):
            values = " | ".join(
                _f(table[v].figures()["f_measure"]) if v in table else "-" for v in shown
            )
            lines.append(f"| {method} (published) | {values} |")
    lines += ["", END]
    return "\n".join(lines) + "\n"


MOVING = {"traffic"}
"""The development set's videos whose camera moves (CDnet's cameraJitter/traffic); every
other one is a still camera, where motion compensation should change nothing."""


def compensation(
    cells: dict[tuple[str, str], dict[str, Any]], videos: list[dict[str, Any]]
) -> list[str]:
    """Each ``X+reg`` against ``X``: object F1 on the moving clip, and on the still
    videos the largest difference and where."""
    pairs = sorted(
        m for m, _ in cells if not m.endswith("+reg") and (f"{m}+reg", videos[0]["video"]) in cells
    )
    pairs = sorted(set(pairs))
    if not pairs:
        return []
    lines = [
        "",
        "### Motion compensation: each `X+reg` against `X` (object F1)",
        "",
        "| method | traffic: X | X+reg | still videos: largest X+reg - X | where | within 0.02 |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for method in pairs:
        moving = [v["video"] for v in videos if v["video"] in MOVING]
        shaken = cells.get((method, moving[0])) if moving else None
        shaken_reg = cells.get((f"{method}+reg", moving[0])) if moving else None
        gaps = [
            (cells[(f"{method}+reg", v["video"])]["f1"] - cells[(method, v["video"])]["f1"], v)
            for v in videos
            if v["video"] not in MOVING
            and (method, v["video"]) in cells
            and (f"{method}+reg", v["video"]) in cells
        ]
        worst = max(gaps, key=lambda g: abs(g[0])) if gaps else None
        within = sum(1 for g, _ in gaps if abs(g) <= 0.02)
        lines.append(
            f"| {method} | {_f(shaken and shaken['f1'])} | {_f(shaken_reg and shaken_reg['f1'])} | "
            f"{'-' if worst is None else f'{worst[0]:+.3f}'} | "
            f"{'-' if worst is None else worst[1]['video']} | {within} of {len(gaps)} |"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", type=Path, nargs="+", help="finished spot-bench run folders")
    parser.add_argument("--devset", type=Path, required=True, help="the development set")
    parser.add_argument("--out", type=Path, help="the page to rewrite (default: print)")
    parser.add_argument("--commit", help="the commit measured (default: git's HEAD)")
    parser.add_argument(
        "--timing",
        type=Path,
        nargs="+",
        help="runs made for speed alone (every method side by side, one thread, a quiet "
        "machine): their fps fill the column instead of the scoring runs'",
    )
    parser.add_argument("--timing-label", default="", help="what the timing runs were")
    args = parser.parse_args(argv)
    commit = (
        args.commit
        or subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False
        ).stdout.strip()
    )
    speed = timing(args.timing) if args.timing else None
    text = leaderboard(
        read_cells(args.runs), read_manifest(args.devset), commit or "?", speed, args.timing_label
    )
    if args.out is None:
        sys.stdout.write(text)
        return 0
    page = args.out.read_text(encoding="utf-8") if args.out.is_file() else ""
    if BEGIN in page and END in page:
        head, rest = page.split(BEGIN, 1)
        page = head + text.rstrip("\n") + rest.split(END, 1)[1]
    else:
        page = text + "\n" + page
    args.out.write_text(page, encoding="utf-8")
    print(f"{args.out}: leaderboard of {len({m for m, _ in read_cells(args.runs)})} methods")
    return 0


if __name__ == "__main__":
    sys.exit(main())
