"""docs/writing-plugins.md, followed literally: its code blocks, run as written."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

from spot_framework.datasets import open_dataset
from spot_framework.registry import get_catalogue

ROOT = Path(__file__).parents[2]
GUIDE = (ROOT / "docs" / "writing-plugins.md").read_text(encoding="utf-8")
EXAMPLE_TOML = ROOT / "examples/spot-plugin-example/src/spot_example_plugin/fd_median.toml"


def blocks(language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", GUIDE, flags=re.S)


def guide_plugin(folder: Path):
    """The guide's stage and hooks as one module, its method file beside it."""
    python = blocks("python")
    (folder / "guide_plugin.py").write_text(python[0] + "\n" + python[1], encoding="utf-8")
    (method,) = [b for b in blocks("toml") if b.startswith('name = "fd-median"')]
    (folder / "fd_median.toml").write_text(method, encoding="utf-8")
    spec = importlib.util.spec_from_file_location("guide_plugin", folder / "guide_plugin.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_guides_method_file_is_the_example_packages():
    (method,) = [b for b in blocks("toml") if b.startswith('name = "fd-median"')]
    assert method == EXAMPLE_TOML.read_text(encoding="utf-8")


def test_the_guides_testing_recipes_run_as_written_and_the_method_tracks(tmp_path):
    from spot_framework import run_method

    module = guide_plugin(tmp_path)
    recipes = [b for b in blocks("python") if "build_catalogue" in b]
    assert len(recipes) == 2
    # the first: the plugin beside the installed ones
    namespace = {"my_plugin_module": module}
    exec(compile(recipes[0], "writing-plugins.md", "exec"), namespace)  # noqa: S102
    method = namespace["method"]
    assert method.stage("denoiser").entry.name == "example.median"
    # the second: entry points off, the built-in plugins registered by hand
    namespace = {"my_plugin_module": module}
    exec(compile(recipes[1], "writing-plugins.md", "exec"), namespace)  # noqa: S102
    catalogue = namespace["catalogue"]
    assert not catalogue.broken and catalogue.method("fd-median")
    assert catalogue.stage("preprocessor", "generic.gray")
    # every kind named: it boxes and tracks (the guide's earlier file ran with identity
    # regions and associator)
    (sequence,) = open_dataset("synthetic-squares:frames=20,size=96,squares=2").sequences()
    frames_of: dict[int, int] = {}
    for result in run_method(method, (f.image for f in sequence.frames())):
        for ident in result.tracks.ids.tolist():
            frames_of[ident] = frames_of.get(ident, 0) + 1
    # the identity associator gives every box a fresh id: no id would last two frames
    assert frames_of and max(frames_of.values()) >= 5
    assert get_catalogue().method("fd")  # the process's own catalogue is untouched


def test_the_guides_score_family_runs_as_written():
    from types import SimpleNamespace

    from spot_framework.registry import build_catalogue
    from spot_framework.scoring.families import family_table
    from spot_framework.scoring.sequence import SequenceScorer

    (block,) = [b for b in blocks("python") if "add_family" in b]
    namespace: dict[str, object] = {}
    exec(compile(block, "writing-plugins.md", "exec"), namespace)  # noqa: S102
    plugin = SimpleNamespace(spot_register_metrics=namespace["spot_register_metrics"])
    catalogue = build_catalogue([("guide", plugin)], entry_points=False)
    assert not catalogue.broken
    scorer = SequenceScorer(families=family_table(catalogue))
    boxes = np.array([[0.0, 0, 10, 10]])
    scorer.update(np.array([1]), boxes, np.array([5]), boxes + [0, 0, 2, 0])
    assert scorer.result()["miou"] == pytest.approx(100 / 120)
