"""Shared fixtures: small generated sequences and a clean plugin catalogue."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent import futures
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from spot_framework.datasets.synthetic import SquaresOptions, SquaresSequence
from spot_framework.jobs import InlineExecutor
from spot_framework.registry import Catalogue, build_catalogue, use_catalogue
from spot_framework.types import Detections, Motion

# pytest-xdist runs the suite in one process per core: each takes one OpenCV thread (as
# the runner gives each of its parallel jobs), so that the workers do not crowd the
# cores with twice their number of threads; the command-line tests' subprocesses
# inherit it. Tests of several threads set them themselves.
if os.environ.get("PYTEST_XDIST_WORKER"):
    import cv2

    os.environ.setdefault("OPENCV_FOR_THREADS_NUM", "1")
    cv2.setNumThreads(int(os.environ["OPENCV_FOR_THREADS_NUM"]))


@pytest.fixture
def squares() -> SquaresSequence:
    """A 96x96, 30-frame scene: two low-contrast 6 px squares over a texture."""
    return SquaresSequence(
        SquaresOptions(frames=30, size=96, squares=2, side=6, contrast=15, speed=2, seed=1)
    )


@pytest.fixture
def isolated_catalogue() -> Iterator[Catalogue]:
    """The installed plugins, loaded afresh and made the default for one test."""
    catalogue = build_catalogue()
    with use_catalogue(catalogue):
        yield catalogue


@pytest.fixture
def fresh_python() -> Callable[[str], str]:
    """Runs Python code in a fresh interpreter (nothing imported yet); returns stdout."""

    def run(code: str) -> str:
        return subprocess.run(
            [sys.executable, "-c", code], check=True, capture_output=True, text=True
        ).stdout

    return run


@pytest.fixture
def plugin_environment() -> Callable[[Path, str, str], dict[str, str]]:
    """Makes the environment of a child process that has a plugin installed."""
    return _plugin_environment


def _plugin_environment(folder: Path, name: str, source: str) -> dict[str, str]:
    """The environment of a child process that has ``source`` installed as a plugin.

    The module ``<name>_plugin`` goes into ``folder`` with a dist-info and its entry
    point, as a distribution would install it, so that pool workers find it too.
    """
    info = folder / f"{name}-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[spot_framework.plugins]\n{name} = {name}_plugin\n")
    (folder / f"{name}_plugin.py").write_text(source)
    path = os.pathsep.join([str(folder), os.environ.get("PYTHONPATH", "")])
    return dict(os.environ, PYTHONPATH=path)


class BrokenOnSubmit(futures.Executor):
    """Runs jobs at once; its ``broken_at``-th submission and those after it find it
    broken, as a process pool is when a worker died after the caller's last wait."""

    def __init__(self, broken_at: int) -> None:
        self.broken_at, self.calls = broken_at, 0

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> futures.Future[Any]:
        self.calls += 1
        if self.calls >= self.broken_at:
            raise BrokenProcessPool("A child process terminated abruptly")
        return InlineExecutor().submit(fn, *args, **kwargs)


@pytest.fixture
def broken_on_submit() -> type[BrokenOnSubmit]:
    """An executor that breaks at its n-th submission (the class)."""
    return BrokenOnSubmit


@pytest.fixture
def run_group() -> Callable[..., subprocess.CompletedProcess[str]]:
    """Runs a command in its own process group, and on a timeout kills the group.

    A hung run's pool workers and fork server would otherwise outlive the test,
    holding its output pipes open.
    """
    return _run_group


def _run_group(
    command: list[str], *, env: dict[str, str], timeout: float
) -> subprocess.CompletedProcess[str]:
    import signal

    process = subprocess.Popen(
        command,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        raise
    return subprocess.CompletedProcess(command, process.returncode, out, err)


WARNING_PLUGIN = """
import warnings
from typing import ClassVar
from pydantic import Field
from spot_framework import hookimpl
from spot_framework.stages import StageConfig
from spot_framework.types import Foreground


class Warns:
    name: ClassVar[str] = "warntest.warns"
    kind: ClassVar[str] = "background"

    class Config(StageConfig):
        threshold: float = Field(15.0, description="foreground above this")

    def __init__(self, config):
        self.threshold = config.threshold
        self.frames = 0

    def reset(self):
        self.frames = 0

    def apply(self, image, motion):
        self.frames += 1
        with warnings.catch_warnings():  # as scoring does: Python forgets what it showed
            warnings.simplefilter("ignore", FutureWarning)
        warnings.warn("this stage warns on every frame", RuntimeWarning, stacklevel=1)
        return Foreground.from_mask(image > self.threshold + 100)


@hookimpl
def spot_register_stages(registry):
    registry.add(Warns)
"""


@pytest.fixture
def warning_plugin() -> str:
    """A plugin (install it with ``plugin_environment``) whose background stage
    ``warntest.warns`` warns on every frame."""
    return WARNING_PLUGIN


# -- associators on cluttered frames (the IoU tracker's and the particle filter's tests) --


def _clutter(rng: np.random.Generator, count: int) -> np.ndarray:
    """Boxes of integer corners, many touching or overlapping, with ties of IoU."""
    corner = rng.integers(0, 60, (count, 2)).astype(float)
    size = rng.integers(1, 6, (count, 2)).astype(float)
    return np.concatenate([corner, corner + size], axis=1)


def _tracked(associator: object, frames: Iterable[np.ndarray]) -> list[tuple[list, list]]:
    """An associator's tracks (boxes and ids) on each frame, the camera shifting a
    fraction of a pixel each frame."""
    shift = np.array([[1, 0, 0.4], [0, 1, -0.3], [0, 0, 1]])
    motion = Motion(shift[None], np.array([True]))
    out = []
    for boxes in frames:
        tracks = associator.associate(Detections(boxes), motion)  # type: ignore[attr-defined]
        out.append((tracks.xyxy.tolist(), tracks.ids.tolist()))
    return out


@pytest.fixture
def clutter() -> Callable[[int, int], list[np.ndarray]]:
    """``clutter(seed, most)``: 25 frames of up to ``most`` crowded boxes each."""

    def frames(seed: int, most: int) -> list[np.ndarray]:
        rng = np.random.default_rng(seed)
        return [_clutter(rng, int(rng.integers(0, most))) for _ in range(25)]

    return frames


@pytest.fixture
def tracked() -> Callable[[object, Iterable[np.ndarray]], list[tuple[list, list]]]:
    """``tracked(associator, frames)``: its tracks on each frame (see ``_tracked``)."""
    return _tracked
