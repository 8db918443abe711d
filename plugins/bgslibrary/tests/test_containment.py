"""The worker's containment, with a fake pybgs: crashes, prints, bad frames, restarts."""

from __future__ import annotations

import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from spot_bgslibrary import client
from spot_bgslibrary.client import BgsLibraryError, Worker
from spot_bgslibrary.stages import Subsense

Square = Callable[..., list[np.ndarray]]
SpotBench = Callable[..., subprocess.CompletedProcess[str]]


def test_masks_come_back_binarised_and_prints_stay_out(
    square: Square, fake_pybgs: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    frames = square(4)
    stage = Subsense()
    got = [stage._classify(f) for f in frames]
    for frame, mask in zip(frames[1:], got[1:], strict=True):
        assert mask.dtype == bool and mask.shape == frame.shape[:2]
        expected = frame.max(axis=2) > 128
        assert np.array_equal(mask[:-1], expected[:-1])
    assert not got[0].any()  # the first frame initialises the model
    assert got[1][-1, -1] and not got[2][-1, -1]  # one model for the whole sequence
    out, _ = capfd.readouterr()
    assert "noise" not in out  # the fake printed on its fd 1 at every frame


def test_labels_below_128_and_three_channel_masks(
    square: Square, fake_pybgs: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("FAKE_BGS", "labels")
    stage = Subsense()
    frame = square(1)[0]
    stage._classify(frame)
    mask = stage._classify(frame)
    assert not mask[0].any()  # 127 (a shadow label) is not foreground
    assert mask[20:28].any()


def test_a_crash_fails_with_the_algorithms_name_and_cleans_up(
    square: Square, fake_pybgs: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("FAKE_BGS", "crash:3")
    stage = Subsense()
    frames = square(3)
    stage._classify(frames[0])
    stage._classify(frames[1])
    assert stage._worker is not None
    folder = stage._worker.folder
    with pytest.raises(BgsLibraryError) as error:
        stage._classify(frames[2])
    message = str(error.value)
    assert "SuBSENSE" in message and "SIGSEGV" in message and "frame 3" in message
    assert "noise for every frame" in message  # its log's tail is quoted
    assert not folder.exists()


def test_an_exception_in_the_algorithm_is_reported(
    square: Square, fake_pybgs: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("FAKE_BGS", "raise:1")
    with pytest.raises(BgsLibraryError, match=r"SuBSENSE failed on frame 1: RuntimeError: "):
        Subsense()._classify(square(1)[0])


def test_reset_starts_a_fresh_algorithm(square: Square, fake_pybgs: Path) -> None:
    frames = square(3)
    stage = Subsense()
    first = [stage._classify(f) for f in frames]
    old = stage._worker
    stage.reset()
    again = [stage._classify(f) for f in frames]
    assert stage._worker is not old and again[1][-1, -1]
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))


def test_frames_are_converted_or_refused(square: Square, fake_pybgs: Path) -> None:
    stage = Subsense()
    grey = square(1)[0].max(axis=2)
    assert stage._classify(grey).shape == grey.shape  # grey becomes BGR
    bgra = np.dstack([square(1)[0], np.full(grey.shape, 255, np.uint8)])
    assert stage._classify(bgra).shape == grey.shape
    with pytest.raises(BgsLibraryError, match="after 64x48 ones"):
        stage._classify(np.zeros((40, 30, 3), np.uint8))
    with pytest.raises(BgsLibraryError, match="takes 8-bit frames, got float32"):
        Subsense()._classify(np.zeros((48, 64, 3), np.float32))
    with pytest.raises(BgsLibraryError, match="shape"):
        Subsense()._classify(np.zeros((48, 64, 2), np.uint8))


def test_a_missing_pybgs_names_both_install_steps(
    square: Square, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(client.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(BgsLibraryError) as error:
        Subsense()._classify(square(1)[0])
    assert "apt-get install" in str(error.value) and "pip install bgslibrary" in str(error.value)


def test_a_pybgs_that_fails_to_load_names_both_steps_too(
    square: Square, fake_pybgs: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("FAKE_BGS", "broken-import")
    with pytest.raises(BgsLibraryError) as error:
        Subsense()._classify(square(1)[0])
    assert "libopencv_core.so.406" in str(error.value)
    assert "apt-get install" in str(error.value)


def test_an_algorithm_this_pybgs_lacks(fake_pybgs: Path) -> None:
    with pytest.raises(BgsLibraryError, match=r"PAWCS is not in this pybgs.*SigmaDelta, SuBSENSE"):
        Worker("PAWCS", "")
    assert client.available_algorithms() == ["SigmaDelta", "SuBSENSE", "ViBe"]


def test_the_worker_ends_with_its_stage(square: Square, fake_pybgs: Path) -> None:
    stage = Subsense()
    stage._classify(square(1)[0])
    assert stage._worker is not None
    process, folder = stage._worker._process, stage._worker.folder
    del stage
    import gc

    gc.collect()
    assert process.poll() is not None and not folder.exists()


def test_a_crash_fails_its_own_cell_and_the_run_goes_on(
    fake_pybgs: Path, monkeypatch: pytest.MonkeyPatch, spot_bench: SpotBench
) -> None:
    import json

    monkeypatch.setenv("FAKE_BGS", "crash:5")
    viso = "synthetic-viso:frames=12,size=96"
    done = spot_bench("run", "--methods", "subsense,fd", "--datasets", viso, "--json")
    assert done.returncode == 1, done.stderr  # a failed cell
    cells = {c["method"]: c for c in json.loads(done.stdout)["cells"]}
    assert cells["fd"]["status"] == "ok"
    assert cells["subsense"]["status"] == "failed"
    assert "SuBSENSE was killed by SIGSEGV on frame 5" in cells["subsense"]["error"]
