"""With the real BGSLibrary: the stages give pybgs's own masks, reproducibly, contained.

Skipped, with the reason, where pybgs is not installed (see the conftest).
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from spot_bgslibrary import algorithms as alg
from spot_bgslibrary.client import BgsLibraryError, Worker, available_algorithms
from spot_bgslibrary.stages import STAGES, SigmaDelta, Subsense, Vibe

pytestmark = pytest.mark.pybgs
Square = Callable[..., list[np.ndarray]]

DIRECT = textwrap.dedent(
    """
    import os, sys
    import numpy as np
    frames = np.load(sys.argv[1])
    os.dup2(2, 1)  # BGSLibrary's prints
    import pybgs
    model = getattr(pybgs, sys.argv[2])()
    np.save(sys.argv[3], np.stack([np.asarray(model.apply(f)) for f in frames]))
    """
)


def direct(algorithm: str, frames: list[np.ndarray], xml: str, folder: Path) -> np.ndarray:
    """pybgs's masks of ``frames``, run by hand in a fresh process (the reference)."""
    (folder / "config").mkdir(parents=True)
    (folder / "config" / f"{algorithm}.xml").write_text(xml)
    np.save(folder / "frames.npy", np.stack(frames))
    subprocess.run(
        [sys.executable, "-c", DIRECT, "frames.npy", algorithm, "masks.npy"],
        cwd=folder,
        check=True,
        capture_output=True,
    )
    return np.load(folder / "masks.npy")


def test_every_curated_algorithm_is_in_this_pybgs() -> None:
    assert {stage.algorithm for stage in STAGES} <= set(available_algorithms())


@pytest.mark.parametrize("stage_class", [Subsense, SigmaDelta])
def test_the_stage_gives_pybgs_own_masks(
    stage_class: type[Subsense], square: Square, tmp_path: Path
) -> None:
    frames = square(25)
    stage = stage_class()
    ours = np.stack([stage._classify(f) for f in frames])
    reference = direct(stage.algorithm, frames, alg.xml_text(stage.config), tmp_path)
    assert not ours[0].any()  # the first frame initialises the model
    assert np.array_equal(ours[1:], reference[1:] == 255)
    assert ours[5:].any()


def test_masks_do_not_depend_on_what_ran_before(square: Square) -> None:
    frames = square(25)
    runs = []
    for _ in range(2):  # two stages in one process: in-process pybgs would differ
        for stage in (SigmaDelta(), Subsense()):
            runs.append(np.stack([stage._classify(f) for f in frames]))
    assert np.array_equal(runs[0], runs[2]) and np.array_equal(runs[1], runs[3])


def test_the_parameters_reach_the_algorithm(square: Square) -> None:
    frames = square(20)
    counts = {}
    for radius in (10, 120):
        stage = Vibe(alg.VibeConfig(radius=radius))
        counts[radius] = sum(int(stage._classify(f).sum()) for f in frames)
    assert counts[120] < counts[10]


def test_a_real_crash_fails_its_own_call_only(square: Square) -> None:
    frame = square(1)[0][..., :1]  # BGSLibrary's SigmaDelta cannot take one channel
    with Worker("SigmaDelta", alg.xml_text(alg.SigmaDeltaConfig())) as worker:
        with pytest.raises(BgsLibraryError, match="SigmaDelta (was killed by|exited|failed)"):
            for _ in range(3):
                worker.apply(np.ascontiguousarray(frame))


def test_through_the_command_line_json_stays_clean(tmp_path: Path) -> None:
    done = subprocess.run(
        [
            Path(sys.executable).with_name("spot-bench"),
            "run",
            "--methods",
            "subsense,bgs-vibe",
            "--datasets",
            "synthetic-viso:frames=12,size=96",
            "--out",
            tmp_path / "out",
            "--json",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr
    cells = json.loads(done.stdout)["cells"]
    assert {c["method"] for c in cells} == {"subsense", "bgs-vibe"}
    assert all(c["status"] == "ok" for c in cells)
    assert not (tmp_path / "config").exists()  # BGSLibrary wrote nothing where it ran
