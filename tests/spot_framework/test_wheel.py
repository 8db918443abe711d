"""The wheel holds every module and data file of the three packages (an editable
install, which the tests otherwise run against, would hide a missing one)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[2]
PACKAGES = {
    "spot_framework": ROOT / "spot_framework",
    "spot_stages": ROOT / "plugins" / "spot_stages",
    "spot_baselines": ROOT / "baselines" / "spot_baselines",
}


@pytest.mark.slow
def test_the_wheel_holds_every_module_and_data_file(tmp_path):
    build = ROOT / "build"
    existed = build.exists()
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(tmp_path), str(ROOT)],
        check=True, capture_output=True, cwd=tmp_path,
    )  # fmt: skip
    if not existed:  # setuptools builds in the tree: leave it as it was
        shutil.rmtree(build, ignore_errors=True)
    (wheel,) = tmp_path.glob("*.whl")
    inside = set(zipfile.ZipFile(wheel).namelist())
    expected = {
        f"{package}/{path.relative_to(folder).as_posix()}"
        for package, folder in PACKAGES.items()
        for path in folder.rglob("*")
        if path.is_file() and "__pycache__" not in path.parts
    }
    assert any(name.endswith(".toml") for name in expected)  # method files are data too
    assert sorted(expected - inside) == []
