"""The real development set in one command (benchmarks/make_dev_set.py) and its
leaderboard (benchmarks/real_footage.py), on tiny git repositories of each layout."""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import cv2
import numpy as np
import pytest

from spot_framework.cli import main
from spot_framework.datasets import open_dataset

BENCHMARKS = Path(__file__).parents[3] / "benchmarks"
pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")


def script(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"_benchmark_{name}", BENCHMARKS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[f"_benchmark_{name}"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def video(folder: Path, first: int, frames: int, prefix: str = "in", roi: str | None = None):
    (folder / "input").mkdir(parents=True)
    (folder / "groundtruth").mkdir()
    for n in range(first, first + frames):
        image = np.full((24, 32, 3), 90, np.uint8)
        image[8:14, 2 + 2 * n : 8 + 2 * n] = 220
        mask = np.zeros((24, 32), np.uint8)
        mask[8:14, 2 + 2 * n : 8 + 2 * n] = 255
        cv2.imwrite(str(folder / "input" / f"{prefix}{n:06d}.png"), image)
        cv2.imwrite(str(folder / "groundtruth" / f"gt{n:06d}.png"), mask)
    if roi is not None:
        (folder / "temporalROI.txt").write_text(roi)


def repository(folder: Path) -> tuple[Path, str]:
    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(folder), *args], check=True, capture_output=True, text=True
        ).stdout.strip()

    git("init", "-q")
    git("add", "-A")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "data")
    return folder / ".git", git("rev-parse", "HEAD")


@pytest.mark.slow
def test_the_development_set_is_built_in_one_command_and_read_as_it_is(tmp_path, monkeypatch):
    make = script("make_dev_set")
    cdnet, sbi = tmp_path / "m6", tmp_path / "fgsegnet"
    video(cdnet / "databases/changedetection/highway", 1, 6, roi="3 6")
    video(cdnet / "databases/traffic", 1, 5, roi="2 5")
    video(cdnet / "databases/fall", 1, 4, roi="2 4000")
    (cdnet / "databases/changedetection/highway/results").mkdir()
    (cdnet / "databases/changedetection/highway/results/x.txt").write_text("not data")
    video(sbi / "SBI2015_dataset/Board", 0, 4, roi="0 3")
    video(sbi / "SBI2015_dataset/Toscana", 0, 3, prefix="Toscana_")
    (sbi / "SBI2015_dataset/other").mkdir()  # a folder the set does not take
    cdnet_git, cdnet_commit = repository(cdnet)
    sbi_git, sbi_commit = repository(sbi)
    monkeypatch.setattr(make, "CDNET_COMMIT", cdnet_commit)
    monkeypatch.setattr(make, "SBI_COMMIT", sbi_commit)
    monkeypatch.setattr(make, "SBI_SEQUENCES", ("Board", "Toscana"))
    videos = [v for v in make.VIDEOS if v.repository == make.CDNET_REPO]
    videos = [v.__class__(**{**v.__dict__, "commit": cdnet_commit}) for v in videos]
    videos += [
        make.Video("sbi2015", n, make.SBI_REPO, sbi_commit, f"SBI2015_dataset/{n}", "note")
        for n in ("Board", "Toscana")
    ]
    monkeypatch.setattr(make, "VIDEOS", tuple(videos))
    out = tmp_path / "devset"
    args = ["--out", str(out), "--cdnet-git", str(cdnet_git), "--sbi-git", str(sbi_git)]
    assert make.main(args) == 0
    manifest = json.loads((out / "MANIFEST.json").read_text())
    assert [(r["category"], r["video"], r["frames"]) for r in manifest] == [
        ("baseline", "highway", 6),
        ("cameraJitter", "traffic", 5),
        ("dynamicBackground", "fall", 4),
        ("sbi2015", "Board", 4),
        ("sbi2015", "Toscana", 3),
    ]
    assert manifest[0]["commit"] == cdnet_commit and manifest[3]["commit"] == sbi_commit
    assert not (out / "baseline/highway/results").exists()  # only the video's own files
    assert make.main(["--out", str(out), "--check"]) == 0
    with pytest.warns(UserWarning, match="2-4000 runs past the last frame"):
        sequences = {s.name: s for s in open_dataset(f"cdnet:{out}").sequences()}
    assert sequences["Toscana"].scored_frames == range(0, 3)
    assert sequences["fall"].scored_frames == range(1, 4)
    (out / "sbi2015/Board/input/in000003.png").unlink()
    assert make.main(["--out", str(out), "--check"]) == 1

    # the leaderboard of a run on it, written between its markers
    (out / "sbi2015/Board").joinpath("input/in000003.png").write_bytes(
        (out / "sbi2015/Board/input/in000002.png").read_bytes()
    )
    run = tmp_path / "run"
    main(["run", "--methods", "fd,fd+reg", "--datasets", f"cdnet:{out}", "--out", str(run)])
    page = tmp_path / "page.md"
    page.write_text(
        "# title\n\n<!-- leaderboard:begin -->\nstale table\n<!-- leaderboard:end -->\n\nkept\n"
    )
    board = script("real_footage")
    assert board.main(["--devset", str(out), str(run), "--out", str(page), "--commit", "c"]) == 0
    text = page.read_text()
    assert text.startswith("# title") and text.endswith("kept\n") and "stale table" not in text
    assert "Measured at c" in text and "| fd | " in text and "| fd+reg | " in text
    cells = json.loads((run / "results.json").read_text())["cells"]
    f1 = {c["sequence"]: c["f1"] for c in cells if c["method"] == "fd"}
    groups = [[f1["highway"]], [f1["traffic"]], [f1["fall"]], [f1["Board"], f1["Toscana"]]]
    overall = np.mean([np.mean(g) for g in groups])  # the mean of the categories' means
    assert f"| fd | {overall:.3f} |" in text
    assert "### Motion compensation" in text and "GMM Stauffer-Grimson (published)" in text
