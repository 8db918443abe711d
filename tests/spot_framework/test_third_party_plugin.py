"""A separate distribution with its own entry point extends the framework unchanged.

The example in examples/spot-plugin-example is installed for real (pip, dist-info
metadata and all) into a temporary folder put on the path of a child process.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).parents[2] / "examples" / "spot-plugin-example"


@pytest.fixture(scope="module")
def plugin_site(tmp_path_factory) -> Path:
    target = tmp_path_factory.mktemp("site")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--no-index",
            "--target",
            str(target),
            str(EXAMPLE),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    assert list(target.glob("spot_example_plugin-*.dist-info/entry_points.txt"))
    return target


def child_env(site: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(site), env.get("PYTHONPATH", "")])
    return env


@pytest.mark.slow
def test_stage_appears_in_list(plugin_site):
    result = subprocess.run(
        [sys.executable, "-m", "spot_framework.cli", "list", "--json"],
        capture_output=True,
        text=True,
        check=True,
        env=child_env(plugin_site),
    )
    document = json.loads(result.stdout)
    denoisers = {s["name"]: s["plugin"] for s in document["stages"]["denoiser"]}
    assert denoisers["example.median"] == "example"
    assert any(m["name"] == "fd-median" for m in document["methods"])
    assert document["broken"] == []


def test_stage_runs_inside_a_method(plugin_site):
    script = """
import json
from spot_framework import load_method, run_method
from spot_framework.datasets.synthetic import SquaresOptions, SquaresSequence
seq = SquaresSequence(SquaresOptions(frames=12, size=64, squares=1, contrast=40, seed=2))
method = load_method("fd-median")
results = list(run_method(method, seq.frames()))
frames_of = {}
for r in results:
    for i in r.tracks.ids.tolist():
        frames_of[i] = frames_of.get(i, 0) + 1
print(json.dumps({"denoiser": method.stage("denoiser").entry.name,
                  "detections": sum(len(r.detections) for r in results),
                  "longest_track": max(frames_of.values(), default=0)}))
"""
    result = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        check=True,
        env=child_env(plugin_site),
    )
    report = json.loads(result.stdout)
    assert report["denoiser"] == "example.median"
    assert report["detections"] >= 8
    # tracked: identity association would give every box a fresh id (a track of 1)
    assert report["longest_track"] >= 4
