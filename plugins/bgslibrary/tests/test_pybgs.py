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
from spot_bgslibrary.stages import (
    STAGES,
    Asbl,
    BgsBackground,
    Lobster,
    Pawcs,
    Pbas,
    SigmaDelta,
    Subsense,
    Vibe,
)

pytestmark = pytest.mark.pybgs
Square = Callable[..., list[np.ndarray]]
SpotBench = Callable[..., subprocess.CompletedProcess[str]]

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


CHANGES: list[tuple[type[BgsBackground], dict[str, object], dict[str, object]]] = [
    # (stage, the base config's fields, a change of one field)
    *[
        (Subsense, {}, {field: value})
        for field, value in {
            "lbsp_threshold": 0.9,
            "desc_dist_offset": 20,
            "min_color_dist": 90,
            "samples": 5,
            "min_matches": 1,
            "moving_avg_samples": 2,
        }.items()
    ],
    *[
        (Pawcs, {}, {field: value})
        for field, value in {
            "lbsp_threshold": 0.9,
            "desc_dist_offset": 20,
            "min_color_dist": 80,
            "max_words": 2,
            "moving_avg_samples": 2,
        }.items()
    ],
    *[
        (Lobster, {}, {field: value})
        for field, value in {
            "lbsp_threshold": 0.9,
            "lbsp_offset": 40,
            "desc_dist": 20,
            "color_dist": 90,
            "samples": 3,
            "min_matches": 1,
        }.items()
    ],
    *[
        (Pbas, {}, {field: value})
        for field, value in {
            "input_blur": False,
            "output_blur": False,
            "alpha": 0.0,
            "beta": 10.0,
            "samples": 3,
            "min_matches": 1,
            "r_incdec": 0.9,
            "r_lower": 60,
            "r_scale": 1,
            "t_dec": 5.0,
            "t_inc": 100,
            "t_init": 2,
            "t_lower": 18,
            "t_upper": 18,
        }.items()
    ],
    *[
        (Vibe, {}, {field: value})
        for field, value in {"radius": 60, "min_matches": 5, "subsampling": 1}.items()
    ],
    (Asbl, {}, {"learning_frames": 10}),
    (Asbl, {"learning_frames": 10}, {"alpha_learn": 0.9}),
    (Asbl, {}, {"alpha_detection": 0.9}),
    (Asbl, {}, {"threshold": 60}),
    *[
        (SigmaDelta, {}, {field: value})
        for field, value in {
            "amplification": 4,
            "min_variance": 60,
            "max_variance": 20,
        }.items()
    ],
]


def noisy_clip(square: Square) -> list[np.ndarray]:
    """The moving square with sensor noise and a slow brightening: every parameter of
    a model has something to change on it."""
    rng = np.random.default_rng(11)
    out = []
    for t, frame in enumerate(square(30)):
        noise = rng.normal(0, 6, frame.shape) + t * 1.5
        out.append(np.clip(frame + noise, 0, 255).astype(np.uint8))
    return out


@pytest.mark.parametrize(
    ("stage_class", "base", "change"),
    CHANGES,
    ids=[f"{s.algorithm}-{next(iter(c))}" for s, _, c in CHANGES],
)
def test_every_parameter_reaches_the_algorithm(
    stage_class: type[BgsBackground],
    base: dict[str, object],
    change: dict[str, object],
    square: Square,
) -> None:
    frames = noisy_clip(square)

    def run(fields: dict[str, object]) -> np.ndarray:
        stage = stage_class(stage_class.Config(**fields))
        return np.stack([stage._classify(f) for f in frames])

    key = (stage_class, tuple(sorted(base.items())))
    if key not in BASE_MASKS:  # each base run once
        BASE_MASKS[key] = run(base)
    assert not np.array_equal(BASE_MASKS[key], run({**base, **change}))


BASE_MASKS: dict[tuple[type[BgsBackground], tuple[tuple[str, object], ...]], np.ndarray] = {}


def test_a_real_crash_fails_its_own_call_only(square: Square) -> None:
    frame = square(1)[0][..., :1]  # BGSLibrary's SigmaDelta cannot take one channel
    with Worker("SigmaDelta", alg.xml_text(alg.SigmaDeltaConfig())) as worker:
        with pytest.raises(BgsLibraryError, match="SigmaDelta (was killed by|exited|failed)"):
            for _ in range(3):
                worker.apply(np.ascontiguousarray(frame))


def test_through_the_command_line_json_stays_clean(tmp_path: Path, spot_bench: SpotBench) -> None:
    viso = "synthetic-viso:frames=12,size=96"
    done = spot_bench("run", "--methods", "subsense,bgs-vibe", "--datasets", viso, "--json")
    assert done.returncode == 0, done.stderr
    cells = json.loads(done.stdout)["cells"]
    assert {c["method"] for c in cells} == {"subsense", "bgs-vibe"}
    assert all(c["status"] == "ok" for c in cells)
    assert not (tmp_path / "config").exists()  # BGSLibrary wrote nothing where it ran


def test_a_study_tunes_them_like_any_other_method(tmp_path: Path, spot_bench: SpotBench) -> None:
    viso = "synthetic-viso:frames=16,size=96,sequences=3"
    methods = "subsense,two-points"
    done = spot_bench(
        "study", "--methods", methods, "--datasets", viso, "--budget", 2, "--out", "study"
    )
    assert done.returncode == 0, done.stderr
    rows = json.loads((tmp_path / "study" / "study.json").read_text())["rows"]
    assert {row["method"] for row in rows} == {"subsense", "two-points"}
    assert all(row["samples"] == 2 for row in rows)
    tuned = {key for row in rows for key in row["best_configuration"]}
    assert "background.lbsp_threshold" in tuned  # subsense's [space]
