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
    assert (
        "m.toml:15: [scale] reference: Input should be a finite number" in capsys.readouterr().err
    )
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


def _run(tmp_path: Path, name: str = "o") -> Path:
    out = tmp_path / name
    main(["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(out)])
    return out


def _edit_cell(out: Path, **fields: object) -> Path:
    import json

    (path,) = (out / "cells").glob("*.json")
    cell = json.loads(path.read_text())
    path.write_text(json.dumps(cell | fields))
    document = json.loads((out / "results.json").read_text())
    for row in document["cells"]:
        row.update(fields)
    (out / "results.json").write_text(json.dumps(document))
    return path


def test_item_6_a_cell_whose_f1_contradicts_its_counts_is_recomputed_with_a_warning(
    tmp_path, capsys
):
    import json

    out = _run(tmp_path)
    capsys.readouterr()
    cell = json.loads(next((out / "cells").glob("*.json")).read_text())
    path = _edit_cell(out, f1=0.99)
    main(["report", str(out)])
    err = capsys.readouterr().err
    assert f"cells/{path.stem}.json: f1 0.99 contradicts its counts" in err
    report = (out / "report.md").read_text()
    assert "0.990" not in report and f"{cell['f1']:.3f}" in report


def test_item_10_a_count_that_is_not_a_number_names_the_cell_and_field(tmp_path, capsys):
    out = _run(tmp_path)
    path = _edit_cell(out, tp="12")
    with pytest.raises(SystemExit) as refused:
        main(["report", str(out)])
    assert refused.value.code == 2
    assert f"cells/{path.stem}.json: field 'tp' is '12', not a count" in capsys.readouterr().err


def test_item_5_runs_of_another_scoring_version_are_not_merged(tmp_path, capsys):
    import json

    a, b = _run(tmp_path, "a"), _run(tmp_path, "b")
    document = json.loads((b / "results.json").read_text())
    document["meta"]["scoring_version"] = 1
    (b / "results.json").write_text(json.dumps(document))
    with pytest.raises(SystemExit) as refused:
        main(["report", str(a), str(b), "--out", str(tmp_path / "ab")])
    assert refused.value.code == 2
    assert "scored by different scoring versions" in capsys.readouterr().err
    document["meta"]["scoring_version"] = json.loads((a / "results.json").read_text())["meta"][
        "scoring_version"
    ]
    document["meta"]["version"] = "0.0.1"
    (b / "results.json").write_text(json.dumps(document))
    main(["report", str(a), str(b), "--out", str(tmp_path / "ab")])
    assert "different versions of spot-framework" in capsys.readouterr().err


@pytest.mark.slow
def test_item_13_a_full_disk_while_recording_leaves_no_temporary_file(
    tmp_path, monkeypatch, capsys
):
    import errno

    from mcap.writer import Writer

    def full(self: Writer) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Writer, "finish", full)
    out = tmp_path / "o"
    with pytest.raises(SystemExit) as stopped:
        main(["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(out), "--record"])
    assert stopped.value.code == 1
    assert "the disk is full" in capsys.readouterr().err
    assert [p.name for p in out.rglob("*") if ".tmp" in p.name] == []


def test_item_4_masks_whose_foreground_is_not_255_are_counted_as_cdnet_does_but_said(tmp_path):
    import cv2
    import numpy as np

    from spot_framework.evaluation.masks import MaskValueWarning, evaluate_masks

    video = tmp_path / "data" / "baseline" / "v"
    (video / "input").mkdir(parents=True)
    (video / "groundtruth").mkdir()
    for n in range(1, 4):
        mask = np.zeros((16, 16), np.uint8)
        mask[4:8, 4:8] = 255
        cv2.imwrite(str(video / "input" / f"in{n:06d}.jpg"), np.zeros((16, 16, 3), np.uint8))
        cv2.imwrite(str(video / "groundtruth" / f"gt{n:06d}.png"), mask)
    (video / "temporalROI.txt").write_text("1 3")
    pred = tmp_path / "pred" / "baseline" / "v"
    pred.mkdir(parents=True)
    for n in range(1, 4):
        mask = np.zeros((16, 16), np.uint8)
        mask[4:8, 4:8] = 1  # foreground written as 1
        cv2.imwrite(str(pred / f"bin{n:06d}.png"), mask)
    with pytest.warns(MaskValueWarning, match="hold no 255, CDnet's foreground, but 1"):
        report = evaluate_masks(f"cdnet:{tmp_path / 'data'}", tmp_path / "pred")
    assert report["videos"]["v"]["tp"] == 0 and report["videos"]["v"]["fn"] == 3 * 16


@pytest.mark.parametrize("fault", ["empty groundtruth", "a missing mask", "roi past the end"])
def test_items_2_and_9_cdnet_input_that_cannot_be_scored_is_refused_before_any_work(
    tmp_path, capsys, fault
):
    import cv2
    import numpy as np

    video = tmp_path / "data" / "baseline" / "v"
    (video / "input").mkdir(parents=True)
    (video / "groundtruth").mkdir()
    for n in range(1, 6):
        cv2.imwrite(str(video / "input" / f"in{n:06d}.jpg"), np.zeros((16, 16, 3), np.uint8))
        if fault != "empty groundtruth":
            cv2.imwrite(str(video / "groundtruth" / f"gt{n:06d}.png"), np.zeros((16, 16), np.uint8))
    (video / "temporalROI.txt").write_text("50 60" if fault == "roi past the end" else "1 5")
    if fault == "a missing mask":
        (video / "groundtruth" / "gt000003.png").unlink()
    out = tmp_path / "o"
    with pytest.raises(SystemExit) as refused:
        main(
            [
                "run",
                "--methods",
                "fd",
                "--datasets",
                f"cdnet:{tmp_path / 'data'}",
                "--out",
                str(out),
            ]
        )
    assert refused.value.code == 2
    said = capsys.readouterr().err
    expected = {
        "empty groundtruth": "groundtruth: no masks",
        "a missing mask": "no mask for frames 3, inside the scored frames",
        "roi past the end": "holds none of the frames",
    }[fault]
    assert expected in said and "Traceback" not in said
    assert not out.exists()
