"""The third hardening round's items, each numbered as filed (the CDnet-input items, 2,
3, 8, 9 and 14's dataset part, are in datasets/test_frames_and_masks.py)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from spot_framework.cli import main
from spot_framework.errors import UsageError
from spot_framework.files import locked

SQUARES = "synthetic-squares:frames=6,size=48,squares=1,contrast=30"


def test_item_7_a_scale_reference_of_inf_is_refused(tmp_path, capsys):
    method = tmp_path / "m.toml"
    method.write_text(
        'name = "m"\n[preprocessor]\nuse = "generic.gray"\n[registration]\n'
        'use = "generic.identity"\n[background]\nuse = "opencv.mog2"\n[denoiser]\n'
        'use = "generic.morphology"\n[regions]\nuse = "generic.components"\n'
        '[associator]\nuse = "generic.iou"\n[scale]\nreference = inf\n'
        'areas = ["regions.min_area"]\n'
    )
    with pytest.raises(SystemExit) as refused:
        main(["run", "--methods", str(method), "--datasets", SQUARES, "--out", str(tmp_path / "o")])
    assert refused.value.code == 2
    assert "m.toml:15: [scale] reference: Input should be a finite number" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_item_14_object_size_nan_says_it_is_not_a_number(capsys):
    with pytest.raises(SystemExit) as refused:
        main(["dataset", "stats", "synthetic-squares:object_size=nan", "--no-luminance"])
    assert refused.value.code == 2
    assert "'object_size': Input should be a finite number" in capsys.readouterr().err


def test_item_11_an_out_behind_a_file_is_a_usage_error_naming_it(tmp_path, capsys):
    (tmp_path / "f").write_text("not a folder")
    with pytest.raises(SystemExit) as refused:
        main(["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(tmp_path / "f/sub")])
    assert refused.value.code == 2
    assert f"--out {tmp_path / 'f/sub'}: a file is in the way" in capsys.readouterr().err


def test_item_11_an_out_that_cannot_be_written_is_a_usage_error_naming_it(tmp_path, monkeypatch):
    def refuse(self: Path, *args: object, **kwargs: object) -> None:
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "mkdir", refuse)  # as for an unprivileged user
    with pytest.raises(UsageError, match="no permission to write there"):
        with locked(tmp_path / "o"):
            pass


@pytest.mark.parametrize("command", ["run", "tune"])
def test_item_12_a_dask_executor_without_the_extra_leaves_no_folder(
    tmp_path, monkeypatch, capsys, command
):
    real = importlib.util.find_spec

    def without_distributed(name: str, *args: object) -> object:
        return None if name == "distributed" else real(name, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(importlib.util, "find_spec", without_distributed)
    out = tmp_path / "o"
    args = (
        ["run", "--methods", "fd", "--datasets", SQUARES]
        if command == "run"
        else ["tune", "--method", "fd", "--datasets", SQUARES, "--budget", "2"]
    )
    with pytest.raises(SystemExit) as refused:
        main([*args, "--executor", "dask://127.0.0.1:1", "--out", str(out)])
    assert refused.value.code == 2
    assert "needs the optional extra" in capsys.readouterr().err
    assert not out.exists()
