"""Fixtures: frames with a moving square, and a fake ``pybgs`` for the worker to load.

The fake stands in for BGSLibrary where the real one is not built (and lets the tests
make it crash, print and refuse on purpose). It is put first on the worker's
``PYTHONPATH`` and on the host's ``sys.path`` (where it is only looked for, never
imported: the host never imports pybgs).
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

FAKE = textwrap.dedent(
    '''
    """A stand-in for pybgs: its behaviour is read from the FAKE_BGS variable."""
    import os
    import signal

    import numpy as np

    MODE = os.environ.get("FAKE_BGS", "")
    if MODE == "broken-import":
        raise ImportError("libopencv_core.so.406: cannot open shared object file")
    print("Python-level noise on stdout")


    class _Fake:
        def __init__(self):
            os.write(1, b"+" + type(self).__name__.encode() + b"() on the C-level stdout\\n")
            self.frames = 0

        def apply(self, frame):
            self.frames += 1
            os.write(1, b"noise for every frame\\n")
            if MODE == f"crash:{self.frames}":
                os.kill(os.getpid(), signal.SIGSEGV)
            if MODE == f"raise:{self.frames}":
                raise RuntimeError("OpenCV(4.6.0) error: (-215) bad frame")
            assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
            mask = np.where(frame.max(axis=2) > 128, 255, 0).astype(np.uint8)
            if MODE == "labels":  # a shadow label and a 3-channel mask
                mask[0, :] = 127
                mask = np.dstack([mask] * 3)
            if self.frames == 2:
                mask[-1, -1] = 255  # marks a model's second frame (the first is not shown)
            return mask


    class SuBSENSE(_Fake): pass
    class ViBe(_Fake): pass
    class SigmaDelta(_Fake): pass


    def read_image(*args): pass
    '''
)


@pytest.fixture
def fake_pybgs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    folder = tmp_path / "fake-pybgs"
    folder.mkdir()
    (folder / "pybgs.py").write_text(FAKE)
    monkeypatch.setenv("PYTHONPATH", str(folder))
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.delenv("FAKE_BGS", raising=False)
    return folder


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Tests marked ``pybgs`` need the real BGSLibrary: skipped, with the reason, without it."""
    if importlib.util.find_spec("pybgs") is not None:
        return
    skip = pytest.mark.skip(
        reason="BGSLibrary (pybgs) is not installed: apt-get install build-essential "
        "cmake libopencv-dev, then pip install bgslibrary==3.3.1"
    )
    for item in items:
        if "pybgs" in item.keywords:
            item.add_marker(skip)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "pybgs: needs the real BGSLibrary (pybgs)")


@pytest.fixture
def spot_bench(tmp_path: Path) -> Callable[..., subprocess.CompletedProcess[str]]:
    """Run the installed ``spot-bench`` with these arguments from ``tmp_path``."""

    def run(*args: object) -> subprocess.CompletedProcess[str]:
        command = [str(Path(sys.executable).with_name("spot-bench")), *map(str, args)]
        return subprocess.run(command, capture_output=True, text=True, cwd=tmp_path)

    return run


@pytest.fixture
def square() -> Callable[..., list[np.ndarray]]:
    return moving_square


def moving_square(frames: int = 30, *, width: int = 64, height: int = 48) -> list[np.ndarray]:
    """Colour frames: fixed noise texture, a bright 8 px square moving right."""
    rng = np.random.default_rng(7)
    background = rng.integers(40, 90, (height, width, 3), dtype=np.uint8)
    out = []
    for t in range(frames):
        frame = background.copy()
        x = 4 + (t * 2) % (width - 12)
        frame[20:28, x : x + 8] = (220, 200, 210)
        out.append(frame)
    return out
