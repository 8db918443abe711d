"""Faults that used to lose data or give a silently wrong score (the second hardening
round's items, each numbered as filed)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from spot_framework.cli import main
from spot_framework.datasets import open_dataset
from spot_framework.errors import ConfigError, UsageError
from spot_framework.files import locked
from spot_framework.methods import load_method
from spot_framework.tuning.settings import ExplorerSettings, StudySettings
from spot_framework.tuning.study import run_study
from spot_framework.tuning.tune import tune_method

SQUARES = "synthetic-squares:frames=8,size=48,squares=1,contrast=30"


def test_1_dataset_make_force_replaces_only_a_folder_it_made(tmp_path, capsys):
    thesis = tmp_path / "p" / "thesis"
    thesis.mkdir(parents=True)
    (thesis / "ch1.tex").write_text("x")
    with pytest.raises(SystemExit) as refused:
        main(["dataset", "make", "viso:frames=3,size=64", "--out", str(tmp_path / "p"), "--force"])
    assert refused.value.code == 2
    assert "was not made by 'spot-bench dataset make'" in capsys.readouterr().err
    assert (thesis / "ch1.tex").read_text() == "x"  # untouched
    scene = tmp_path / "scene"
    main(["dataset", "make", "viso:frames=3,size=64", "--out", str(scene)])
    main(["dataset", "make", "viso:frames=2,size=64", "--out", str(scene), "--force"])
    assert len(list((scene / "img").iterdir())) == 2  # a folder it made: replaced


def test_4_frames_numbered_without_padding_are_read_in_frame_order(tmp_path):
    for number in range(1, 13):
        image = np.full((16, 16, 3), number * 10, np.uint8)  # the frame's number, as grey
        cv2.imwrite(str(tmp_path / f"{number}.png"), image)
    (sequence,) = open_dataset(f"images:{tmp_path}").sequences()
    greys = [int(frame.image[0, 0, 0]) for frame in sequence.frames()]
    assert greys == [10 * n for n in range(1, 13)]  # not 1, 10, 11, 12, 2, ...


def test_5_tune_and_study_refuse_data_without_ground_truth_before_any_work(tmp_path):
    for number in range(1, 6):
        cv2.imwrite(str(tmp_path / f"{number:03d}.png"), np.zeros((16, 16, 3), np.uint8))
    unlabelled = f"images:{tmp_path}"
    with pytest.raises(UsageError, match="has no ground truth; a tune scores every sample"):
        tune_method(load_method("fd"), [unlabelled], out=tmp_path / "tune")
    with pytest.raises(UsageError, match="has no ground truth; a study scores every sample"):
        run_study([load_method("fd")], [unlabelled], out=tmp_path / "study")
    assert not (tmp_path / "tune").exists() and not (tmp_path / "study").exists()


@pytest.mark.slow
def test_2_a_skipped_frame_counts_its_boxes_as_missed_in_run_evaluate_and_tune(tmp_path):
    from spot_framework.bench import TrackCollector, run_cell
    from spot_framework.datasets.mot import write_mot_file
    from spot_framework.evaluation.boxes import evaluate
    from spot_framework.tuning.grid import evaluate_shared

    scene = tmp_path / "scene"
    main(["dataset", "make", "viso:frames=12,size=64", "--out", str(scene)])
    for number in (5, 12):  # one frame in the middle and the last one cannot be read
        (scene / "img" / f"{number:06d}.jpg").write_bytes(b"not an image")
    (sequence,) = open_dataset(f"mot:{scene}:on_error=skip").sequences()
    truth = sequence.ground_truth
    boxes = sum(len(truth.for_frame(index)) for index in range(truth.num_frames))
    method = load_method("fd")
    tracks = TrackCollector()
    with pytest.warns(UserWarning, match="skipped"):
        cell = run_cell(method, sequence, dataset="d", observers=[tracks])
    assert cell.frames == 10
    assert (
        cell.scores["tp"] + cell.scores["fn"] == boxes
    )  # each box once: the skipped ones missed, none twice
    write_mot_file(tmp_path / "pred" / f"{sequence.name}.txt", *tracks.arrays())
    scores = evaluate(scene, tmp_path / "pred")["sequences"][sequence.name]
    with pytest.warns(UserWarning, match="skipped"):
        (tuned,) = evaluate_shared(method, [{}], sequence)
    assert (cell.scores["tp"], cell.scores["fp"], cell.scores["fn"]) == (
        scores["tp"],
        scores["fp"],
        scores["fn"],
    )
    assert (tuned.tp, tuned.fp, tuned.fn) == (
        cell.scores["tp"],
        cell.scores["fp"],
        cell.scores["fn"],
    )


@pytest.mark.parametrize("command", ["tune", "study"])
def test_12_a_second_tune_or_study_on_one_folder_is_refused(tmp_path, command):
    out = tmp_path / "out"
    with locked(out, "tune"):  # as a first tune holds it while it runs
        with pytest.raises(UsageError, match="is in use by another spot-bench command"):
            if command == "tune":
                tune_method(
                    load_method("fd"),
                    [SQUARES],
                    out=out,
                    explorer=ExplorerSettings(strategy="random", budget="2"),
                )
            else:
                run_study(
                    [load_method("fd")],
                    [SQUARES],
                    out=out,
                    design=StudySettings(budget=2, strategy="random"),
                )
    assert not (out / "samples.csv").exists() and not (out / "study.json").exists()


@pytest.mark.parametrize("command", ["run", "tune", "study"])
def test_9_sigterm_before_the_cells_run_exits_143(tmp_path, monkeypatch, capsys, command):
    from spot_framework import methods
    from spot_framework.cli.signals import Terminated

    def terminated(*args, **kwargs):  # SIGTERM while the methods load (planning)
        raise Terminated()

    monkeypatch.setattr(methods, "load_method", terminated)
    arguments = {
        "run": ["--methods", "fd"],
        "tune": ["--method", "fd"],
        "study": ["--methods", "fd"],
    }[command]
    with pytest.raises(SystemExit) as stopped:
        main([command, *arguments, "--datasets", SQUARES, "--out", str(tmp_path / "o")])
    assert stopped.value.code == 143  # was 130, "aborted"
    assert "terminated" in capsys.readouterr().err


@pytest.mark.slow
def test_9_sigterm_while_the_results_are_written_finishes_them_then_exits_143(
    tmp_path, monkeypatch, capsys
):
    import os
    import signal

    from spot_framework import runner

    written = runner.write_results

    def terminated_while_writing(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)  # as `timeout` sends it, mid-write
        return written(*args, **kwargs)

    monkeypatch.setattr(runner, "write_results", terminated_while_writing)
    out = tmp_path / "o"
    with pytest.raises(SystemExit) as stopped:
        main(["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(out)])
    assert stopped.value.code == 143
    assert (out / "results.json").exists() and (out / "report.md").exists()  # report lost
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the caller's, given back


@pytest.mark.slow
def test_14_a_stray_file_in_cells_is_ignored_with_a_warning(tmp_path, capsys):
    out = tmp_path / "run"
    main(["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(out)])
    for name, text in (("a", "null"), ("b", "[1, 2]"), ("c", '{"status": "ok"}')):
        (out / "cells" / f"{name}.json").write_text(text)
    capsys.readouterr()
    main(["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(out)])  # exited 1
    assert capsys.readouterr().err.count("not a cell's result: ignored") == 3
    main(["report", str(out)])  # raised TypeError


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["run", "-m", "fd", "--max-size", "nan"], "nan is not a finite number"),
        (["run", "-m", "fd", "--max-size", "inf"], "inf is not a finite number"),
        (["tune", "--method", "fd", "--seed", "-1"], "--seed"),
        (["run", "-m", "fd", "--executor", "dask://"], "write dask://HOST:PORT"),
    ],
)
def test_18_bad_numbers_and_addresses_are_usage_errors(tmp_path, capsys, arguments, message):
    with pytest.raises(SystemExit) as stopped:
        main([*arguments, "--datasets", SQUARES, "--out", str(tmp_path / "o")])
    assert stopped.value.code == 2
    assert message in capsys.readouterr().err


def test_18_a_frame_cache_budget_of_nan_is_a_usage_error(monkeypatch):
    from spot_framework.datasets.cache import default_limit

    monkeypatch.setenv("SPOT_FRAMEWORK_FRAME_CACHE_MB", "nan")
    with pytest.raises(UsageError, match="must be a number >= 0"):
        default_limit()


@pytest.mark.slow
def test_10_report_rebuilds_when_cells_are_newer_than_results_json(tmp_path, capsys):
    import os
    import shutil

    first, second = tmp_path / "first", tmp_path / "second"
    main(["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(first)])
    main(["run", "--methods", "mog2", "--datasets", SQUARES, "--out", str(second)])
    # a second run on the first folder finished its mog2 cell, then was killed
    (cell,) = (second / "cells").glob("*.json")
    shutil.copy(cell, first / "cells" / cell.name)
    later = (first / "results.json").stat().st_mtime_ns + 10**9
    os.utime(first / "cells" / cell.name, ns=(later, later))
    capsys.readouterr()
    main(["report", str(first)])
    assert "1 cells are newer than results.json; rebuilt it from 2 cells" in (
        capsys.readouterr().err
    )
    report = (first / "report.md").read_text()
    assert "| mog2 |" in report and "| fd |" in report  # the report showed fd alone


def test_18_a_score_edited_into_samples_csv_that_is_not_a_number_is_named(tmp_path):
    import csv

    from spot_framework.errors import DataError

    out = tmp_path / "tune"
    settings = ExplorerSettings(strategy="random", budget="3")
    tune_method(load_method("fd"), [SQUARES], out=out, explorer=settings)
    rows = list(csv.reader((out / "samples.csv").open(newline="")))
    rows[2][rows[0].index("f1")] = "abc"
    with (out / "samples.csv").open("w", newline="") as handle:
        csv.writer(handle).writerows(rows)
    with pytest.raises(DataError, match=r"samples.csv, line 3, column 'f1': 'abc' is not a"):
        tune_method(load_method("fd"), [SQUARES], out=out, explorer=settings)  # ValueError


def test_18_a_readme_beside_the_ground_truth_files_is_not_a_sequence(tmp_path):
    from spot_framework.evaluation.boxes import evaluate

    (tmp_path / "gt").mkdir()
    (tmp_path / "gt" / "seq-a.txt").write_text("1,1,10,10,5,5,1,-1,-1,-1\n")
    (tmp_path / "gt" / "README.txt").write_text("Ground truth of seq-a, drawn by hand.\n")
    (tmp_path / "pred").mkdir()
    (tmp_path / "pred" / "seq-a.txt").write_text("1,7,10,10,5,5,1,-1,-1,-1\n")
    with pytest.warns(UserWarning, match="README.txt: not MOTChallenge rows"):
        scores = evaluate(tmp_path / "gt", tmp_path / "pred")
    assert list(scores["sequences"]) == ["seq-a"]  # README was a sequence of its own
    assert scores["sequences"]["seq-a"]["tp"] == 1


def test_18_a_byte_order_mark_in_gt_txt_is_read(tmp_path):
    from spot_framework.datasets.mot import read_mot_file

    path = tmp_path / "gt.txt"
    path.write_bytes(b"\xef\xbb\xbf1,1,10,10,5,5,1,-1,-1,-1\n2,1,11,10,5,5,1,-1,-1,-1\n")
    truth = read_mot_file(path)
    assert truth.frames.tolist() == [0, 1] and truth.xyxy[0].tolist() == [10, 10, 15, 15]


def test_18_labels_cannot_break_the_reports_tables(tmp_path):
    from spot_framework.report import write_report
    from spot_framework.results import aggregate

    row = {
        "method": "a|b\n## x", "dataset": "d", "sequence": "s", "frames": 3, "f1": 0.5,
        "precision": 0.5, "recall": 0.5, "tp": 1, "fp": 1, "fn": 1, "status": "ok",
        "seconds": 1.0, "fps": 3.0,
    }  # fmt: skip
    text = write_report(tmp_path, [row], aggregate([row])).read_text()
    assert "\n## x" not in text and "a\\|b ## x" in text


def test_18_evaluate_with_no_prediction_file_at_all_is_a_usage_error(tmp_path, capsys):
    gt = tmp_path / "seq" / "gt"
    gt.mkdir(parents=True)
    (gt / "gt.txt").write_text("1,1,10,10,5,5,1,-1,-1,-1\n")
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit) as stopped:
        main(["evaluate", "--gt", str(tmp_path / "seq"), "--pred", str(tmp_path / "empty")])
    assert stopped.value.code == 2  # exited 0, every box "missed"
    assert "no prediction files" in capsys.readouterr().err


CONTRACT_PLUGIN = """
from typing import ClassVar
import cv2
import numpy as np
from spot_framework import hookimpl
from spot_framework.stages import EmptyConfig


class Stateless:
    Config = EmptyConfig

    def __init__(self, config=None):
        self.config = config

    def reset(self):  # nothing to forget: the stage keeps no state
        return None


class Twice(Stateless):
    name: ClassVar[str] = "contract.twice"
    kind: ClassVar[str] = "preprocessor"

    def preprocess(self, image):
        grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        return cv2.resize(grey, None, fx=2, fy=2)


class Half(Stateless):
    name: ClassVar[str] = "contract.half"
    kind: ClassVar[str] = "denoiser"

    def denoise(self, mask):
        return mask[::2, ::2]


class Scaled(Stateless):
    name: ClassVar[str] = "contract.scaled"
    kind: ClassVar[str] = "preprocessor"

    def preprocess(self, image):
        return image.astype(np.float32) / 255  # the frame on another scale


class Bytes(Stateless):
    name: ClassVar[str] = "contract.bytes"
    kind: ClassVar[str] = "denoiser"

    def denoise(self, mask):
        return mask.astype(np.uint8) * 255


@hookimpl
def spot_register_stages(registry):
    for stage in (Twice, Half, Scaled, Bytes):
        registry.add(stage)
"""


def _contract_catalogue():
    import types as pytypes

    from spot_framework.registry import build_catalogue

    plugin = pytypes.ModuleType("contract_plugin")
    exec(CONTRACT_PLUGIN, plugin.__dict__)  # noqa: S102 - the test's own plugin source
    return build_catalogue([("contract", plugin)])


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("preprocessor.use=contract.twice", "preprocessor stage 'contract.twice' returned an "
         "image of 96x96 for a 48x48 frame"),
        ("denoiser.use=contract.half", "denoiser stage 'contract.half' returned a mask of "
         "24x24 for a 48x48 frame"),
        ("preprocessor.use=contract.scaled", "preprocessor stage 'contract.scaled' returned "
         "an image of dtype float32: a preprocessor's output is uint8"),
        ("denoiser.use=contract.bytes", "denoiser stage 'contract.bytes' returned a mask of "
         "dtype uint8: a denoiser's output is bool"),
    ],
)  # fmt: skip
def test_7_a_stage_output_against_its_contract_fails_its_cell_naming_the_stage(override, message):
    from spot_framework.bench import run_cell
    from spot_framework.registry import use_catalogue
    from spot_framework.tuning.grid import evaluate_shared

    with use_catalogue(_contract_catalogue()):
        (sequence,) = open_dataset(SQUARES).sequences()
        method = load_method(f"fd:{override}")
        result = run_cell(method, sequence, dataset="squares")
        failures: dict[int, str] = {}
        evaluate_shared(method, [{}], sequence, failures=failures)  # as a tune scores it
    assert result.status == "failed" and message in result.error  # was scored as ok
    assert message in failures[0]


def test_7_track_ids_that_are_not_whole_numbers_are_refused():
    from spot_framework.types import Tracks

    with pytest.raises(ValueError, match="ids must be whole numbers"):
        Tracks(np.zeros((2, 4)), np.array([1.5, 1.7]))
    assert Tracks(np.zeros((2, 4)), np.array([1.0, 2.0])).ids.tolist() == [1, 2]


def _method_file(tmp_path, space: str) -> str:
    path = tmp_path / "m.toml"
    path.write_text(
        'name = "m"\n[preprocessor]\nuse = "generic.gray"\n[registration]\n'
        'use = "generic.flow"\n[background]\nuse = "baseline.frame_difference"\n'
        f"[space]\n{space}\n"
    )
    return str(path)


def test_item_17_a_huge_space_loads_without_walking_its_combinations(tmp_path):
    from spot_framework.methods import space_size

    # 255 x 100 x 2 x 10,001 = 510 million combinations of background and registration
    # knobs: the coverage check used to list them all (gigabytes, minutes)
    space = (
        '"background.threshold" = { min = 0, max = 254, step = 1 }\n'
        '"background.k" = { min = 1, max = 100, step = 1 }\n'
        '"background.compensate" = [true, false]\n'
        '"background.still_below" = { min = 0, max = 100, step = 0.01 }\n'
    )
    method = load_method(_method_file(tmp_path, space))
    assert space_size(method) == 255 * 100 * 2 * 10_001


def test_item_17_a_step_too_fine_or_a_bound_not_finite_is_a_config_error(tmp_path):
    fine = '"background.threshold" = { min = 0, max = 1, step = 1e-9 }'
    with pytest.raises(ConfigError, match="more than the 100,000 a knob may have"):
        load_method(_method_file(tmp_path, fine))
    endless = '"background.threshold" = { min = 0, max = inf, step = 1 }'
    with pytest.raises(ConfigError, match="min, max and step must be finite"):
        load_method(_method_file(tmp_path, endless))


def _mot_sequence(root, ini: str, frames: int = 3, size=(32, 40)):
    sequence = root / "SEQ-01"
    (sequence / "img1").mkdir(parents=True)
    for i in range(frames):
        cv2.imwrite(str(sequence / "img1" / f"{i + 1:06d}.jpg"), np.zeros((*size, 3), np.uint8))
    (sequence / "gt").mkdir()
    (sequence / "gt" / "gt.txt").write_text("1,1,1,1,3,3,1,1,1\n")
    (sequence / "seqinfo.ini").write_text(ini)
    return sequence


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ("frameRate=0", "frameRate = '0': must be a number above 0"),
        ("frameRate=abc", "frameRate = 'abc': must be a number above 0"),
        ("frameRate=nan", "frameRate = 'nan': must be a number above 0"),
        ("frameRate=-5", "frameRate = '-5': must be a number above 0"),
        ("imWidth=abc", "imWidth = 'abc': must be a whole number above 0"),
        ("seqLength=0", "seqLength = '0': must be a whole number above 0"),
        ("imWidth=100\nimHeight=32", "imWidth x imHeight = 100 x 32, but the images are 40 x 32"),
        ("seqLength=5", "seqLength = 5, but"),
    ],
)
def test_item_15_a_seqinfo_value_that_is_wrong_is_named(tmp_path, values, message):
    from spot_framework.errors import DataError

    sequence = _mot_sequence(tmp_path, f"[Sequence]\nname=SEQ-01\n{values}\n")
    with pytest.raises(DataError, match=message.replace("(", r"\(").replace(")", r"\)")):
        list(open_dataset(f"mot:{sequence}").sequences())


def test_item_15_a_percent_sign_or_a_missing_section(tmp_path):
    from spot_framework.errors import DataError

    sequence = _mot_sequence(tmp_path, "[Sequence]\nname=100% SEQ\nframeRate=10\n")
    (only,) = open_dataset(f"mot:{sequence}").sequences()  # '%' is only a character
    assert only.fps == 10
    (sequence / "seqinfo.ini").write_text("name=SEQ-01\n")
    with pytest.raises(DataError, match="not a valid seqinfo.ini"):
        list(open_dataset(f"mot:{sequence}").sequences())
    (sequence / "seqinfo.ini").write_text("[Other]\nname=SEQ-01\n")
    with pytest.raises(DataError, match=r"no \[Sequence\] section"):
        list(open_dataset(f"mot:{sequence}").sequences())


def test_item_15_an_image_folder_linked_to_itself(tmp_path):
    from spot_framework.errors import DataError

    sequence = _mot_sequence(tmp_path, "[Sequence]\nname=SEQ-01\nimDir=img\n")
    (sequence / "img").symlink_to(sequence / "img")
    with pytest.raises(DataError, match="cannot be read"):
        list(open_dataset(f"mot:{sequence}").sequences())


def test_item_15_evaluate_refuses_a_sequence_length_of_zero(tmp_path, capsys):
    sequence = _mot_sequence(tmp_path, "[Sequence]\nname=SEQ-01\nseqLength=0\n")
    (tmp_path / "pred").mkdir()
    (tmp_path / "pred" / "SEQ-01.txt").write_text("1,1,1,1,3,3,1,-1,-1,-1\n")
    with pytest.raises(SystemExit) as exited:
        main(["evaluate", "--gt", str(sequence), "--pred", str(tmp_path / "pred")])
    assert exited.value.code != 0
    assert "seqLength = '0': must be a whole number above 0" in capsys.readouterr().err


CVAT_BOX = '<box frame="{frame}" outside="0" occluded="0" xtl="{x0}" ytl="1" xbr="{x1}" ybr="9"/>'


def _cvat(tmp_path, tracks: str, size: str | None = "6"):
    meta = f"<meta><task><size>{size}</size></task></meta>" if size is not None else ""
    (tmp_path / "b.xml").write_text(f"<annotations>{meta}{tracks}</annotations>")
    folder = tmp_path / "frames"
    folder.mkdir(exist_ok=True)
    for i in range(6):
        cv2.imwrite(str(folder / f"{i + 1:06d}.jpg"), np.zeros((16, 16, 3), np.uint8))
    return f"cvat:{tmp_path}"


def _track(ident="0", **box):
    values = {"frame": 0, "x0": 1, "x1": 9} | box
    return f'<track id="{ident}" label="b">{CVAT_BOX.format(**values)}</track>'


@pytest.mark.parametrize(
    ("tracks", "size", "message"),
    [
        (_track(x1="nan"), "6", r"track 0, frame 0: box \[1.0, 1.0, nan, 9.0\] is not finite"),
        (_track(x1="inf"), "6", "is not finite"),
        (_track(x0="9", x1="1"), "6", "has xbr < xtl"),
        (_track() + _track(), "6", "track id 0 is used by two <track> elements"),
        (_track(ident="x"), "6", "a <track>'s id is 'x', not a whole number"),
        (_track(), "six", r"<meta><task><size> is 'six', not a whole number"),
        (_track(frame="-5"), "6", "track 0, frame -5: frames are numbered from 0"),
        (_track(frame="100000000"), "6", r"past the task's last frame \(5\)"),
        (_track(frame="100000000"), None, "a box on frame 100000000"),
    ],
)
def test_item_16_a_cvat_box_that_cannot_be_scored_is_named(tmp_path, tracks, size, message):
    from spot_framework.errors import DataError

    spec = _cvat(tmp_path, tracks, size)
    with pytest.raises(DataError, match=message):
        list(open_dataset(spec).sequences())


EXITING_PLUGIN = """
from typing import ClassVar
import sys

from spot_framework.hookspecs import hookimpl
from spot_framework.stages import StageConfig
from spot_framework.types import Foreground


class Exits:
    name: ClassVar[str] = "exits.background"
    kind: ClassVar[str] = "background"
    Config: ClassVar[type[StageConfig]] = StageConfig

    def __init__(self, config=None):
        self.config = config or StageConfig()

    def reset(self):
        "A stateless stage has nothing to forget."

    def apply(self, image, motion):
        sys.exit(7)


@hookimpl
def spot_register_stages(registry):
    registry.add(Exits)
"""


def test_item_13_a_stage_calling_sys_exit_fails_its_cell_not_the_run(tmp_path):
    import types as pytypes

    from spot_framework.bench import run_cell
    from spot_framework.registry import build_catalogue, use_catalogue
    from spot_framework.tuning.tune import tune_method

    plugin = pytypes.ModuleType("exits_plugin")
    exec(EXITING_PLUGIN, plugin.__dict__)  # noqa: S102 - the test's own plugin source
    with use_catalogue(build_catalogue([("exits", plugin)])):
        (sequence,) = open_dataset(SQUARES).sequences()
        method = load_method("fd:background.use=exits.background")
        result = run_cell(method, sequence, dataset="squares")
        assert result.status == "failed"
        assert "SystemExit: a stage called sys.exit(7)" in result.error
        # a tune scores such configurations as the failed runs they are, and goes on
        toml = tmp_path / "exits.toml"
        toml.write_text(
            'name = "exits"\n[preprocessor]\nuse = "generic.gray"\n[background]\n'
            'use = "exits.background"\n[denoiser]\nuse = "generic.morphology"\n'
            '[regions]\nuse = "generic.components"\n[associator]\nuse = "generic.iou"\n'
            '[space]\n"denoiser.kernel" = [1, 3]\n'
        )
        with pytest.warns(UserWarning, match="SystemExit"):
            summary = tune_method(
                load_method(str(toml)),
                [SQUARES],
                out=tmp_path / "tune",
                explorer=ExplorerSettings(strategy="grid"),
            )
        assert summary["sequences"]["squares-0"]["samples"] >= 2


def _group(pgid: int) -> list[int]:
    """The live processes of a process group (from /proc)."""
    from pathlib import Path

    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError):
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            found.append(int(entry.name))
    return found


@pytest.mark.slow
@pytest.mark.parametrize("output", ["files", "pipes"])
def test_item_8_a_killed_command_leaves_no_process_behind(tmp_path, output):
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    binary = Path(sys.executable).with_name("spot-bench")
    data = "synthetic-viso:frames=200,size=512,sequences=4"
    commands = {
        "run": ["run", "--methods", "fd,mog2,knn"],
        "tune": ["tune", "--method", "mog2"],
        "study": ["study", "--methods", "fd,mog2", "--budget", "6"],
    }
    if output == "pipes":  # the pipes are the command's whichever it is: one is enough
        commands = {"study": commands["study"]}
    # the three at once, each in its own process group: all it starts can be found
    processes = {
        name: subprocess.Popen(
            [str(binary), *args, "--datasets", data, "-j", "2", "--out", str(tmp_path / name)],
            # to pipes, as under `| tee` or a CI harness, which reaps the command only
            # once its pipes close (the workers hold them): a zombie until then
            stdout=subprocess.PIPE if output == "pipes" else subprocess.DEVNULL,
            stderr=subprocess.PIPE if output == "pipes" else subprocess.DEVNULL,
            start_new_session=True,
        )
        for name, args in commands.items()
    }
    try:
        for _ in range(1200):  # until every pool's workers are up
            if all(len(_group(p.pid)) >= 4 for p in processes.values()):
                break
            time.sleep(0.1)
        for name, process in processes.items():
            assert len(_group(process.pid)) >= 4, f"{name}: the pool never started"
        for process in processes.values():
            os.kill(process.pid, signal.SIGKILL)
            if output == "files":
                process.wait()
        for _ in range(100):  # workers check on their command twice a second
            if not any(_group(p.pid) for p in processes.values()):
                break
            time.sleep(0.1)
        left = {name: _group(p.pid) for name, p in processes.items() if _group(p.pid)}
        assert left == {}, f"left behind: {left}"
        for process in processes.values():  # the pipes close once no process holds them
            process.communicate(timeout=10)
    finally:
        for process in processes.values():
            for pid in _group(process.pid):
                os.kill(pid, signal.SIGKILL)


CRASHING_PLUGIN = EXITING_PLUGIN.replace("exits.background", "crashes.background").replace(
    "sys.exit(7)", "import ctypes\n        ctypes.string_at(0)  # a segfault, as a C extension's"
)


@pytest.mark.slow
def test_item_13_a_segfault_in_process_leaves_results_json_with_the_finished_cells(
    tmp_path, plugin_environment
):
    import json
    import subprocess
    import sys
    from pathlib import Path

    environment = plugin_environment(tmp_path / "site", "crashes", CRASHING_PLUGIN)
    binary = str(Path(sys.executable).with_name("spot-bench"))
    out = tmp_path / "run"
    methods = "fd,mog2,fd:background.use=crashes.background"  # the crash comes last
    crashed = subprocess.run(
        [binary, "run", "--methods", methods, "--datasets", SQUARES, "--out", str(out)],
        env=environment,
        capture_output=True,
        text=True,
    )
    assert crashed.returncode == -11  # nothing in the process can catch it
    document = json.loads((out / "results.json").read_text())  # there was none
    assert [cell["method"] for cell in document["cells"]] == ["fd", "mog2"]
    assert document["meta"]["incomplete"] == "2 of 3 cells; the run had not ended"
    assert "Fatal Python error: Segmentation fault" in crashed.stderr  # where it was
    assert "crashes_plugin.py" in crashed.stderr


def test_item_11_no_half_written_recording_is_left(tmp_path, monkeypatch):
    from spot_framework import runner
    from spot_framework.recording import McapRecorder

    out = tmp_path / "run"
    # what a killed run left: a temporary recording of a process long gone
    stale = out / "record" / "fd" / "x" / ".squares-0.mcap.999999.tmp"
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"half")
    frames = []

    def interrupting(self, frame, preprocessed, result):  # Ctrl-C in the middle of a cell
        frames.append(frame.index)
        if len(frames) == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(McapRecorder, "on_frame", interrupting)
    outcome = runner.run(
        [("fd", load_method("fd"))], [SQUARES], out=out, outputs=runner.Outputs(record=True)
    )
    assert outcome.interrupted is not None
    left = [p.name for p in out.rglob(".*") if ".tmp" in p.name]
    assert left == []  # neither the stale one nor the interrupted cell's


def test_item_3_a_cells_key_covers_its_data(tmp_path, monkeypatch):
    from spot_framework import runner
    from spot_framework.scoring.settings import Scoring

    sequence = _mot_sequence(tmp_path, "[Sequence]\nname=SEQ-01\n")
    spec = f"mot:{sequence}"
    fd = [("fd", load_method("fd"))]

    def key(dataset: str = spec) -> str:
        (cell,) = runner.plan_cells(fd, [dataset], out=tmp_path / "o", scoring=Scoring())
        return cell.key

    first = key()
    assert key() == first  # the same data: the same cell
    gt = sequence / "gt" / "gt.txt"
    gt.write_text("1,1,2,2,3,3,1,1,1\n")  # edited ground truth: another cell
    edited = key()
    assert edited != first
    # the same relative spec run from another folder names other files
    other = tmp_path / "elsewhere"
    _mot_sequence(other, "[Sequence]\nname=SEQ-01\n")
    monkeypatch.chdir(tmp_path)
    here = key("mot:SEQ-01")
    monkeypatch.chdir(other)
    assert key("mot:SEQ-01") != here
    # a rendered scene's key depends on its spec alone, as before
    scene = "synthetic-squares:frames=4"
    (cell,) = runner.plan_cells(fd, [scene], out=tmp_path / "o", scoring=Scoring())
    assert cell.key == runner.cell_key(load_method("fd"), scene, "squares-0", Scoring())


def test_item_3_a_rebuilt_report_never_pools_two_configurations_under_one_label(tmp_path, capsys):
    import json
    import os

    out = tmp_path / "run"
    main(["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(out)])
    (cell,) = list((out / "cells").glob("*.json"))
    # a later run of another configuration under the label 'fd', killed before it
    # wrote results.json: its cell is the newer one
    row = json.loads(cell.read_text())
    row.update(key="0" * 20, tp=0, fp=99)
    newer = out / "cells" / f"{'0' * 20}.json"
    newer.write_text(json.dumps(row))
    os.utime(newer, ns=(cell.stat().st_mtime_ns + 10**9,) * 2)
    (out / "results.json").unlink()
    capsys.readouterr()
    main(["report", str(out)])
    err = capsys.readouterr().err
    cells = json.loads((out / "results.json").read_text())["cells"]
    assert [(c["method"], c["fp"]) for c in cells] == [("fd", 99)]  # the newest, alone
    assert "the older one" in err and "is left out" in err


def test_item_6_an_emptied_tracks_file_runs_its_cell_again(tmp_path, capsys):
    import json

    out = tmp_path / "run"
    main(["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(out)])
    (cell,) = json.loads((out / "results.json").read_text())["cells"]
    assert cell["tp"] + cell["fp"] > 0
    tracks = out / cell["tracks"]
    tracks.write_text("")  # emptied: it was kept, as only its presence was checked
    main(["run", "--methods", "fd", "--datasets", SQUARES, "--out", str(out)])
    assert tracks.read_text().strip()


def test_item_6_true_is_not_a_number_and_1_0_is_not_10(tmp_path):
    from spot_framework.datasets.mot import read_mot_file
    from spot_framework.errors import DataError

    with pytest.raises(ConfigError, match="True is not a number"):
        load_method("fd:background.threshold=true")
    assert load_method("fd:background.compensate=true")  # a flag still takes one
    gt = tmp_path / "gt.txt"
    gt.write_text("1_0,1,1,1,3,3,1,1,1\n")
    with pytest.raises(DataError, match="gt.txt:1: non-numeric field '1_0'"):
        read_mot_file(gt)


def test_item_6_a_file_opencv_opens_but_cannot_decode_is_not_a_video(tmp_path):
    from spot_framework.datasets.loaders import VideoSequence
    from spot_framework.errors import DataError

    garbage = tmp_path / "clip.mp4"
    garbage.write_bytes(b"\x00\x00\x00\x18ftypmp42" + bytes(200))
    try:
        VideoSequence("clip", garbage)
    except DataError as error:  # OpenCV opens it, or not: either way a DataError
        assert "clip.mp4" in str(error)
    else:
        pytest.fail("a file with no decodable frame was taken for a video")


HANGING_PLUGIN = EXITING_PLUGIN.replace("exits.background", "hangs.background").replace(
    "sys.exit(7)", "import time\n        while True:\n            time.sleep(0.01)"
)


@pytest.mark.slow
def test_item_13_a_stage_that_never_returns_fails_its_cell_at_the_timeout(tmp_path):
    import types as pytypes

    from spot_framework import runner
    from spot_framework.jobs import Execution
    from spot_framework.registry import build_catalogue, use_catalogue

    plugin = pytypes.ModuleType("hangs_plugin")
    exec(HANGING_PLUGIN, plugin.__dict__)  # noqa: S102 - the test's own plugin source
    with use_catalogue(build_catalogue([("hangs", plugin)])):
        methods = [
            ("hangs", load_method("fd:background.use=hangs.background")),
            ("fd", load_method("fd")),
        ]
        # without a timeout this run never ends; 1.5 s leave the other cell (its first
        # imports included: the hanging cell scored nothing) all the time it needs
        outcome = runner.run(
            methods, [SQUARES], out=tmp_path / "run", execution=Execution(timeout=1.5)
        )
    status = {row.method: (row.status, row.get("error") or "") for row in outcome.rows}
    assert status["hangs"][0] == "failed"
    assert "CellTimeout: the cell ran past its 1.5 s (--cell-timeout)" in status["hangs"][1]
    assert status["fd"][0] == "ok"  # the next cell runs as usual


HANGING_REGISTRATION_PLUGIN = """
from typing import ClassVar
import threading
import time

from spot_framework.hookspecs import hookimpl
from spot_framework.stages import StageConfig
from spot_framework.types import Motion

RELEASE = threading.Event()  # the test lets the stuck call end once it has its answer


class Hangs:
    name: ClassVar[str] = "hangs.registration"
    kind: ClassVar[str] = "registration"
    Config: ClassVar[type[StageConfig]] = StageConfig

    def __init__(self, config=None):
        self.config = config or StageConfig()
        self.calls = 0

    def reset(self):
        self.calls = 0

    def register(self, image):
        self.calls += 1
        while self.calls > 3 and not RELEASE.is_set():
            time.sleep(0.01)
        return Motion()


@hookimpl
def spot_register_stages(registry):
    registry.add(Hangs)
"""


@pytest.mark.slow
def test_item_13_a_registration_that_never_returns_fails_its_cell_with_the_overlap(tmp_path):
    """The registration of the next frame runs on a second thread (Pipeline.run's
    overlap): the time limit still reaches the cell waiting for it."""
    import types as pytypes

    from spot_framework import runner
    from spot_framework.jobs import Execution, opencv_threads
    from spot_framework.registry import build_catalogue, use_catalogue

    plugin = pytypes.ModuleType("hangs_registration_plugin")
    exec(HANGING_REGISTRATION_PLUGIN, plugin.__dict__)  # noqa: S102 - the test's own source
    try:
        with use_catalogue(build_catalogue([("hangs", plugin)])), opencv_threads(2):
            methods = [
                ("hangs", load_method("fd:registration.use=hangs.registration")),
                ("fd", load_method("fd")),
            ]
            outcome = runner.run(
                methods, [SQUARES], out=tmp_path / "run", execution=Execution(timeout=1.5)
            )
    finally:
        plugin.RELEASE.set()
    status = {row.method: (row.status, row.get("error") or "") for row in outcome.rows}
    assert status["hangs"][0] == "failed"
    assert "CellTimeout: the cell ran past its 1.5 s (--cell-timeout)" in status["hangs"][1]
    assert status["fd"][0] == "ok"


INTERRUPTING_PLUGIN = EXITING_PLUGIN.replace("exits.background", "interrupts.background").replace(
    "sys.exit(7)", "raise KeyboardInterrupt"
)


@pytest.mark.slow
def test_item_13_a_stage_raising_keyboard_interrupt_fails_its_cell_not_the_run(tmp_path, capsys):
    import json
    import signal
    import types as pytypes

    from spot_framework.bench import run_cell
    from spot_framework.cli import main
    from spot_framework.errors import interrupt
    from spot_framework.registry import build_catalogue, use_catalogue

    plugin = pytypes.ModuleType("interrupts_plugin")
    exec(INTERRUPTING_PLUGIN, plugin.__dict__)  # noqa: S102 - the test's own plugin source
    with use_catalogue(build_catalogue([("interrupts", plugin)])):
        (sequence,) = open_dataset(SQUARES).sequences()
        method = load_method("fd:background.use=interrupts.background")
        # from Python, without the command line's Ctrl-C handler: it is the caller's
        with pytest.raises(KeyboardInterrupt):
            run_cell(method, sequence, dataset="squares")
        previous = signal.signal(signal.SIGINT, interrupt)
        try:
            result = run_cell(method, sequence, dataset="squares")
        finally:
            signal.signal(signal.SIGINT, previous)
        assert result.status == "failed"
        assert "KeyboardInterrupt: a stage raised it" in result.error
        # the command line: that cell fails, the others run, results.json is written
        with pytest.raises(SystemExit) as exited:
            main(["run", "--methods", "fd,fd:background.use=interrupts.background",
                  "--datasets", SQUARES, "--out", str(tmp_path / "run"), "--json"])  # fmt: skip
        assert exited.value.code == 1
        cells = json.loads(capsys.readouterr().out)["cells"]
        assert [c["status"] for c in cells] == ["ok", "failed"]
        assert signal.getsignal(signal.SIGINT) is previous  # put back


@pytest.mark.slow
def test_item_11_a_full_disk_stops_the_run_with_what_it_kept(tmp_path, monkeypatch, capsys):
    import errno
    import json

    from spot_framework import runner
    from spot_framework.cli import main

    real = runner.write_mot_file
    written = []

    def filling(path, *args):  # the disk fills as the second cell writes its tracks
        if written:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        written.append(path)
        real(path, *args)

    monkeypatch.setattr(runner, "write_mot_file", filling)
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exited:
        main(["run", "--methods", "fd,mog2,knn", "--datasets", SQUARES, "--out", str(out)])
    assert exited.value.code == 1
    message = capsys.readouterr().err
    assert "error: the disk is full (No space left on device writing" in message
    assert f"the 1 finished cells are in {out / 'cells'}" in message
    assert "rerun with --out" in message and "Traceback" not in message
    assert len(json.loads((out / "results.json").read_text())["cells"]) == 1
    assert [p.name for p in out.rglob("*") if ".tmp" in p.name] == []

    # and when results.json cannot be written either, it says how to get it later
    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(out / "results.json"))

    monkeypatch.setattr(runner, "write_results", full)
    with pytest.raises(SystemExit):
        main(["run", "--methods", "fd,mog2,knn", "--datasets", SQUARES, "--out", str(out)])
    assert f"could not be written either: run spot-bench report {out}" in capsys.readouterr().err


SOMETIMES_HANGING_PLUGIN = """
from typing import ClassVar
import time

from pydantic import Field

from spot_framework.hookspecs import hookimpl
from spot_framework.stages import StageConfig
from spot_framework.types import Foreground


class HangsConfig(StageConfig):
    hang: int = Field(0, ge=0, le=1, description="1: never return")


class SometimesHangs:
    name: ClassVar[str] = "sometimes.background"
    kind: ClassVar[str] = "background"
    Config: ClassVar[type[StageConfig]] = HangsConfig

    def __init__(self, config=None):
        self.config = config or HangsConfig()

    def reset(self):
        "A stateless stage has nothing to forget."

    def apply(self, image, motion):
        while self.config.hang:
            time.sleep(0.01)
        return Foreground.from_mask(image > 128)


@hookimpl
def spot_register_stages(registry):
    registry.add(SometimesHangs)
"""


@pytest.mark.slow
def test_item_13_a_tune_scores_a_configuration_that_never_returns_as_nothing(tmp_path):
    import types as pytypes

    from spot_framework.jobs import Execution
    from spot_framework.registry import build_catalogue, use_catalogue
    from spot_framework.tuning.tune import tune_method

    plugin = pytypes.ModuleType("sometimes_plugin")
    exec(SOMETIMES_HANGING_PLUGIN, plugin.__dict__)  # noqa: S102 - the test's own plugin source
    toml = tmp_path / "sometimes.toml"
    toml.write_text(
        'name = "sometimes"\n[preprocessor]\nuse = "generic.gray"\n[background]\n'
        'use = "sometimes.background"\n[denoiser]\nuse = "generic.morphology"\n'
        '[regions]\nuse = "generic.components"\n[associator]\nuse = "generic.iou"\n'
        '[space]\n"background.hang" = [0, 1]\n'
    )
    with use_catalogue(build_catalogue([("sometimes", plugin)])):
        # without a limit this tune never ends: the configuration that hangs runs past
        # it (a batch past it is tried again configuration by configuration) and is
        # scored as nothing; the defaults (sample 0) are scored as usual
        with pytest.warns(UserWarning, match=r"'background.hang': 1\} ran past 1 s alone"):
            summary = tune_method(
                load_method(str(toml)),
                [SQUARES],
                out=tmp_path / "tune",
                explorer=ExplorerSettings(strategy="grid"),
                execution=Execution(timeout=1.0),
            )
    rows = (tmp_path / "tune" / "samples.csv").read_text().splitlines()
    assert len(rows) == 1 + 2
    hung = next(row for row in rows[1:] if ",1," in row)
    assert ",0,0," in hung  # no true or false positive: every box missed
    assert summary["sequences"]["squares-0"]["samples"] == 2


def test_item_11_a_full_disk_ends_a_tune_with_one_message_and_keeps_its_samples(
    tmp_path, monkeypatch, capsys
):
    import errno

    from spot_framework.cli import main
    from spot_framework.tuning.log import SampleLog

    real = SampleLog.add

    def filling(self, row):  # the disk fills as the third sample is appended
        if len(self.rows) == 2:
            raise OSError(errno.ENOSPC, "No space left on device", str(self.path))
        real(self, row)

    monkeypatch.setattr(SampleLog, "add", filling)
    out = tmp_path / "tune"
    with pytest.raises(SystemExit) as exited:
        main(["tune", "--method", "fd", "--datasets", SQUARES, "--budget", "5", "--out", str(out)])
    assert exited.value.code == 1
    message = capsys.readouterr().err
    assert f"error: the disk is full (No space left on device writing {out}" in message
    assert "give the same command again to resume" in message and "Traceback" not in message
    assert len((out / "samples.csv").read_text().splitlines()) == 1 + 2  # kept
