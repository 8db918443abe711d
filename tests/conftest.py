"""Shared fixtures: small generated sequences and a clean plugin catalogue."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable, Iterator

import pytest

from spot_framework.datasets.synthetic import SquaresOptions, SquaresSequence
from spot_framework.registry import Catalogue, build_catalogue, use_catalogue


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
