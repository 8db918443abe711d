"""Results unchanged by a refactor: a fixed set of runs, tunes and a study, compared.

Runs the same commands with two installs of ``spot-bench`` (say, wheels of two
commits in two virtual environments) and compares their results.json, results.csv,
samples.csv, tune.json and study.json byte for byte once the timing fields are taken
out (seconds, fps, timing conditions, per-stage times: they differ run to run).

    python benchmarks/check_identical.py --before /tmp/venv-a/bin/spot-bench \
        --after /tmp/venv-b/bin/spot-bench --work /tmp/identical

Exit 0 when every file is identical, 1 with the differing files named otherwise.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

TABLE = Path(__file__).resolve().parent / "data" / "slambench_orbslam2.csv"
DATA = "synthetic-viso:frames=24,size=128,sequences=2"
BABOON = "synthetic-baboon:frames=24,size=128"
COMMANDS: list[tuple[str, list[str]]] = [
    ("run-local", ["run", "--methods", "spot,spot-plus,mog2,fd,vibe+reg", "--datasets", DATA]),
    (
        "run-jobs2",
        ["run", "--methods", "spot,knn,sigma-delta", "--datasets", f"{DATA},{BABOON}", "-j", "2"],
    ),
    (
        "run-iou",
        ["run", "--methods", "mog2,fd", "--datasets", DATA, "--protocol", "iou:0.3"],
    ),
    ("tune-grid", ["tune", "--method", "fd", "--datasets", DATA, "-j", "2"]),
    (
        "tune-sherlock",
        [
            "tune", "--method", "spot", "--datasets", DATA, "--strategy", "sherlock",
            "--budget", "12", "--seed", "3",
        ],
    ),
    (
        "tune-table",
        [
            "tune-table", str(TABLE), "--minimise", "time,error", "--strategy", "sherlock",
            "--budget", "30", "--seed", "1",
        ],
    ),
    (
        "study",
        [
            "study", "--methods", "fd,mog2", "--datasets", DATA, "--budget", "6", "-j", "2",
        ],
    ),
]  # fmt: skip

TIMING_KEYS = {
    "seconds", "fps", "timing", "stage_seconds", "elapsed", "started", "finished",
    "explorer_seconds_per_sample", "default_ms_per_frame", "ms_per_frame", "tune_seconds",
}  # fmt: skip


def strip_timing(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: strip_timing(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list):
        return [strip_timing(v) for v in value]
    return value


def normalised(path: Path) -> str:
    text = path.read_text(encoding="utf-8")
    if path.suffix == ".json":
        return json.dumps(strip_timing(json.loads(text)), indent=1, sort_keys=False)
    if path.suffix == ".csv":
        rows = list(csv.reader(io.StringIO(text)))
        if not rows:
            return ""
        keep = [i for i, name in enumerate(rows[0]) if name not in TIMING_KEYS]
        lines = [",".join(row[i] for i in keep if i < len(row)) for row in rows]
        # a parallel tune appends samples as they finish: compare them as a set
        return (
            "\n".join([lines[0], *sorted(lines[1:])])
            if path.name.endswith("samples.csv")
            else "\n".join(lines)
        )
    return text


def collect(out: Path) -> dict[str, str]:
    files = {}
    for pattern in (
        "results.json",
        "results.csv",
        "samples.csv",
        "tune.json",
        "summary.json",
        "study.json",
    ):
        for path in sorted(out.rglob(pattern)):
            files[str(path.relative_to(out))] = normalised(path)
    return files


def run_all(binary: str, work: Path) -> dict[str, dict[str, str]]:
    work.mkdir(parents=True, exist_ok=True)
    outputs = {}
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    for name, arguments in COMMANDS:
        out = work / name
        command = [binary, *arguments, "--out", str(out)]
        done = subprocess.run(command, cwd=work, env=env, capture_output=True, text=True)
        if done.returncode == 2 and arguments[0] == "tune-table":  # an install before 2026-12-23
            command = [command[0], "tune", "--table", *command[2:]]
            done = subprocess.run(command, cwd=work, env=env, capture_output=True, text=True)
        if done.returncode != 0:
            sys.exit(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
        outputs[name] = collect(out)
    return outputs


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--before", required=True, help="spot-bench of the reference install")
    parser.add_argument("--after", required=True, help="spot-bench of the install to check")
    parser.add_argument("--work", type=Path, required=True, help="a folder for the outputs")
    options = parser.parse_args()
    before = run_all(options.before, options.work / "before")
    after = run_all(options.after, options.work / "after")
    differing = []
    compared = 0
    for name, files in before.items():
        for path, text in files.items():
            compared += 1
            if after[name].get(path) != text:
                differing.append(f"{name}/{path}")
        differing += [f"{name}/{p} (only after)" for p in after[name] if p not in files]
    print(f"{compared} files compared over {len(COMMANDS)} commands")
    for line in differing:
        print(f"differs: {line}")
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main())
