"""The spot-bench command line: listing, errors, exit codes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from spot_framework.cli import main


def run_cli(capsys, *args: str) -> tuple[int, str, str]:
    code = 0
    try:
        main(list(args))
    except SystemExit as exit_:
        code = int(exit_.code or 0)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_list_json_names_every_stage_with_its_plugin(capsys):
    code, out, _ = run_cli(capsys, "list", "--json", "--verbose")
    assert code == 0
    document = json.loads(out)
    plugins = {
        item["name"]: item["plugin"] for kind in document["stages"].values() for item in kind
    }
    assert plugins["baseline.frame_difference"] == "spot_baselines"
    assert plugins["generic.morphology"] == "generic_stages"
    morphology = next(
        s for s in document["stages"]["denoiser"] if s["name"] == "generic.morphology"
    )
    kernel = next(f for f in morphology["config"] if f["name"] == "kernel")
    assert kernel["default"] == 3 and ">=1" in kernel["range"] and kernel["description"]
    assert any(m["name"] == "fd" for m in document["methods"])
    assert document["broken"] == []


def test_list_prints_tables(capsys):
    code, out, _ = run_cli(capsys, "list")
    assert code == 0
    assert "background stages" in out and "baseline.frame_difference" in out


def test_list_gives_each_methods_tune_space(capsys):
    from spot_framework.methods import load_method, space_grid

    code, out, _ = run_cli(capsys, "list", "--json")
    methods = {m["name"]: m for m in json.loads(out)["methods"]}
    assert methods["spot"]["configurations"] == 19200  # Table 3.1 with the defaults' s = 32
    assert methods["fd"]["configurations"] == len(space_grid(load_method("fd")))
    code, out, _ = run_cli(capsys, "list")
    assert "6 parameters, 19,200 configurations" in out


def test_usage_errors_exit_2_without_traceback(capsys):
    code, _, err = run_cli(capsys, "list", "--nope")
    assert code == 2 and "No such option" in err
    code, _, err = run_cli(capsys, "frobnicate")
    assert code == 2 and "Traceback" not in err


def test_tune_without_a_target_is_a_usage_error(capsys):
    code, _, err = run_cli(capsys, "tune")
    assert code == 2 and "Missing option '--method'" in err
    code, _, err = run_cli(capsys, "tune", "--table", "t.csv")  # the table's tune moved
    assert code == 2 and "its own command: spot-bench tune-table t.csv" in err
    code, _, err = run_cli(capsys, "tune", "--table", "t.csv", "--knobs", "k*", "--minimise", "a")
    assert code == 2 and "its own command: spot-bench tune-table" in err
    code, _, err = run_cli(capsys, "tune-table", str(SLAMBENCH))
    assert code == 2 and "--minimise and/or --maximise" in err


SLAMBENCH = Path(__file__).parents[2] / "benchmarks" / "data" / "slambench_orbslam2.csv"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("tune-table", str(SLAMBENCH), "--minimise", "time,error", "--transfer", "s.csv"),
         "No such option '--transfer'"),
        (("tune-table", str(SLAMBENCH), "--minimise", "time,error", "--jobs", "2"),
         "No such option '--jobs'"),
        (("--method", "fd", "--maximise", "recall"), "--maximise belongs to the design-space"),
        (("tune-table", str(SLAMBENCH), "--minimise", "time", "--strategy", "grid",
          "--patience", "3"), "--patience applies to --strategy sherlock, not grid"),
        (("--method", "fd", "--strategy", "random", "--surrogate", "rf", "--batch", "2"),
         "--surrogate, --batch apply to --strategy sherlock, not random"),
        (("--method", "fd", "--patience", "3"), "--patience applies to --strategy sherlock"),
        (("--method", "fd", "--pool", "1000"), "--pool applies to --strategy sherlock"),
        (("--method", "fd", "--protocol", "iou:0.5", "--max-size", "9"),
         "--max-size applies to --protocol problem2 or final, not iou:0.5"),
        (("tune-table", str(SLAMBENCH), "--minimise", "time,error", "--max-size", "9"),
         "No such option '--max-size'"),
    ],
)  # fmt: skip
def test_tune_refuses_options_that_would_be_ignored(capsys, tmp_path, args, message):
    out = tmp_path / "out"
    command = () if args[0] == "tune-table" else ("tune",)
    code, _, err = run_cli(capsys, *command, *args, "--out", str(out))
    assert code == 2 and message in err and "Traceback" not in err
    assert not out.exists()  # refused before anything is written


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("run", "-m", "fd", "--executor", "local", "--jobs", "2"),
         "--jobs 2 needs --executor process"),
        (("run", "-m", "fd", "--protocol", "problem1", "--max-size", "9"),
         "--max-size applies to --protocol problem2 or final, not problem1"),
        (("evaluate", "--gt", "g", "--pred", "p", "--protocol", "iou:0.5", "--max-size", "9"),
         "--max-size applies to --protocol problem2 or final, not iou:0.5"),
    ],
)  # fmt: skip
def test_run_and_evaluate_refuse_options_that_would_be_ignored(capsys, tmp_path, args, message):
    out = tmp_path / "out"
    extra = ("--out", str(out)) if args[0] == "run" else ()
    code, _, err = run_cli(capsys, *args, *extra)
    assert code == 2 and message in err and "Traceback" not in err
    assert not out.exists()


def test_tune_option_errors_are_usage_errors(capsys, tmp_path):
    code, _, err = run_cli(
        capsys, "tune", "--method", "fd", "--objectives", "precision,speed", "--out", str(tmp_path)
    )
    assert code == 2 and "unknown speed" in err and "Traceback" not in err
    code, _, err = run_cli(
        capsys,
        "tune",
        "--method",
        "fd",
        "--transfer",
        str(tmp_path / "none.csv"),
        "--out",
        str(tmp_path),
    )
    assert code == 2 and "none.csv: no such file" in err
    table = Path(__file__).parents[2] / "benchmarks" / "data" / "slambench_orbslam2.csv"
    code, _, err = run_cli(
        capsys,
        "tune-table",
        str(table),
        "--minimise",
        "time,error",
        "--strategy",
        "sherlock",
        "--surrogate",
        "svm",
        "--budget",
        "12",
        "--out",
        str(tmp_path),
    )
    assert code == 2 and "--surrogate 'svm': choose from" in err


def test_console_script_is_installed():
    result = subprocess.run(
        [sys.executable, "-m", "spot_framework.cli", "version"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert result.stdout.startswith("spot-framework ")


def test_run_scores_fd_on_squares(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # its default --out is ./spot-results/<time>
    code, out, _ = run_cli(
        capsys, "run", "--methods", "fd", "--datasets", "synthetic-squares", "--json"
    )
    assert code == 0
    (cell,) = json.loads(out)["cells"]
    assert cell["method"] == "fd" and cell["status"] == "ok"
    assert cell["tp"] + cell["fn"] == 40 * 3  # 3 squares in each of 40 frames
    assert len(list((tmp_path / "spot-results").glob("*/results.json"))) == 1
    assert cell["f1"] > 0.7


def test_run_with_unknown_method_is_a_usage_error(capsys):
    code, _, err = run_cli(capsys, "run", "--methods", "fdd")
    assert code == 2 and "unknown method 'fdd'" in err and "Traceback" not in err


def test_an_internal_error_is_one_line_and_exit_code_1(capsys, monkeypatch):
    import importlib.metadata

    def broken(name):
        raise RuntimeError("metadata store is corrupt")

    monkeypatch.setattr(importlib.metadata, "version", broken)
    monkeypatch.delenv("SPOT_FRAMEWORK_TRACEBACK", raising=False)
    code, _, err = run_cli(capsys, "version")
    assert code == 1
    assert "RuntimeError: metadata store is corrupt" in err and "Traceback" not in err
    assert "test_cli.py:" in err  # where it was raised
    monkeypatch.setenv("SPOT_FRAMEWORK_TRACEBACK", "1")
    with pytest.raises(RuntimeError):
        main(["version"])


def test_the_command_line_shows_a_repeated_warning_once_on_one_line(capsys, monkeypatch):
    import importlib.metadata
    import warnings

    def stale(name):
        # as each sequence's scoring does: a catch_warnings block makes Python
        # forget which warnings it has shown, so its own once-per-place repeats
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
        warnings.warn("the metadata is stale", UserWarning, stacklevel=1)
        warnings.warn("a slow path", RuntimeWarning, stacklevel=1)
        return "1.0"

    monkeypatch.setattr(importlib.metadata, "version", stale)
    before = warnings.showwarning
    code, out, err = run_cli(capsys, "version")
    assert code == 0 and out.count("1.0") == 5  # five packages, five warnings of each
    assert err.splitlines() == [
        "warning: the metadata is stale",
        "warning: RuntimeWarning: a slow path",
    ]
    assert warnings.showwarning is before  # in-process callers get theirs back


def test_tune_prints_a_summary_table(capsys, tmp_path):
    table = Path(__file__).parents[2] / "benchmarks" / "data" / "slambench_orbslam2.csv"
    code, out, _ = run_cli(
        capsys,
        "tune-table",
        str(table),
        "--minimise",
        "time,error",
        "--strategy",
        "random",
        "--budget",
        "30",
        "--out",
        str(tmp_path),
    )
    assert code == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["samples"] == 30
    assert "pareto points" in out and f"{summary['adrs']:.4g}" in out
    assert "hypervolume" in out and f"{summary['hypervolume']:.4g}" in out


def test_tune_on_precision_and_recall_shows_ap_not_the_same_number_again(capsys, tmp_path):
    dataset = "synthetic-squares:frames=8,size=48,squares=2,contrast=30"
    code, out, _ = run_cli(
        capsys,
        "tune",
        "--method",
        "fd",
        "--datasets",
        dataset,
        "--strategy",
        "random",
        "--budget",
        "6",
        "--out",
        str(tmp_path),
    )
    assert code == 0
    (entry,) = json.loads((tmp_path / "summary.json").read_text())["sequences"].values()
    assert entry["ap"] == pytest.approx(entry["hypervolume"])  # why the table shows one
    assert f"{entry['ap']:.4g}" in out and "hypervolume" not in out


def test_the_command_line_imports_nothing_heavy_before_a_command_runs(fresh_python):
    # run and tune start a process pool's fork server before the framework's heavy
    # imports, so that the two overlap; importing the package must not undo that
    code = (
        "import sys, spot_framework, spot_framework.cli; "
        "print(sorted(m for m in ('numpy', 'cv2', 'pydantic') if m in sys.modules)); "
        "spot_framework.load_method; print('numpy' in sys.modules)"
    )
    assert fresh_python(code).split("\n")[:2] == ["[]", "True"]


def test_every_public_name_of_the_package_resolves():
    import spot_framework

    for name in spot_framework.__all__:
        assert getattr(spot_framework, name) is not None, name
    assert set(spot_framework.__all__) <= set(dir(spot_framework))
    assert spot_framework.Pipeline.__module__ == "spot_framework.pipeline"


@pytest.mark.slow
def test_tune_prints_each_front_and_names_the_best_f1_configuration(capsys, tmp_path, monkeypatch):
    from spot_framework.cli import tune

    monkeypatch.setattr(tune, "FRONT_ROWS", 2)
    dataset = "synthetic-squares:frames=8,size=48,squares=2,contrast=30"
    out = tmp_path / "t"
    code, printed, _ = run_cli(capsys, "tune", "--method", "fd", "-d", dataset, "--out", str(out))
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    (name,) = summary["sequences"]
    front = pd.read_csv(out / f"pareto-{name}.csv")
    assert f"Pareto front of {name}: {len(front)} configuration" in printed
    assert "background.threshold" in printed and "precision" in printed
    assert len(front) > 2 and f"{len(front) - 2} more in" in printed  # the rest: a caption
    best = summary["sequences"][name]["best_f1_configuration"]
    samples = pd.read_csv(out / "samples.csv")
    chosen = samples[(samples[list(best)] == pd.Series(best)).all(axis=1)]
    assert chosen["f1"].iloc[0] == pytest.approx(samples["f1"].max())
    assert summary["knobs"] == list(best)


def test_dataset_make_refuses_a_non_empty_folder_unless_forced(capsys, tmp_path):
    out = tmp_path / "scene"
    assert run_cli(capsys, "dataset", "make", "viso:frames=6,size=64", "--out", str(out))[0] == 0
    code, _, err = run_cli(capsys, "dataset", "make", "viso:frames=3,size=64", "--out", str(out))
    assert code == 2 and "is not empty" in err and "--force" in err
    assert len(list((out / "img").iterdir())) == 6  # untouched
    code, _, _ = run_cli(
        capsys, "dataset", "make", "viso:frames=3,size=64", "--out", str(out), "--force"
    )
    assert code == 0 and len(list((out / "img").iterdir())) == 3  # no frame of the old scene
    assert "seqLength=3" in (out / "seqinfo.ini").read_text().replace(" ", "")


def test_method_lists_keep_overrides_of_fields_with_digits_together():
    from spot_framework.specs import split_specs

    text = "knn:background.history=100,background.dist2_threshold=100,fd"
    assert split_specs(text) == ["knn:background.history=100,background.dist2_threshold=100", "fd"]


def test_tables_at_80_columns_fold_text_and_never_cut_numbers(monkeypatch, capsys):
    from rich.console import Console

    from spot_framework.cli import display
    from spot_framework.cli import run as cli_module

    width = [80]
    monkeypatch.setattr(display, "terminal", lambda stderr=False: Console(width=width[0]))
    long = "fd:background.threshold=20,denoiser.kernel=3,regions.min_area=4"
    rows = [
        {"method": long, "dataset": "synthetic-viso:frames=300,size=512", "precision": 0.9612,
         "recall": 0.5, "f1": 0.6578, "mota": -15.40612, "idf1": 0.25, "hota": 0.1,
         "fps": 1234.5, "status": "ok", "timing": "a"},
    ]  # fmt: skip
    cli_module.print_summary(rows, "final")
    out = capsys.readouterr().out
    assert "…" not in out and max(len(line) for line in out.splitlines()) <= 80
    for number in ("0.658", "0.961", "0.500", " ok "):  # F1, P, R always, whole
        assert number in out, number
    assert "left out at this width: mota, idf1, fps" in out
    width[0] = 160  # room for every column
    cli_module.print_summary(rows, "final")
    out = capsys.readouterr().out
    for number in ("-15.406", "1234.5", "0.250"):
        assert number in out, number
    assert "left out" not in out


def test_list_verbose_names_the_identity_stages_of_each_method(capsys, tmp_path):
    code, out, _ = run_cli(capsys, "list", "--json")
    methods = {m["name"]: m for m in json.loads(out)["methods"]}
    assert methods["fd"]["identity"] == ["registration"]  # fd registers no motion
    assert methods["spot"]["identity"] == []
    code, out, _ = run_cli(capsys, "list", "--verbose")
    assert "identity stages" in out


def test_a_missing_optional_dependency_is_one_error_before_any_cell(capsys, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # as if not installed
    code, _, err = run_cli(
        capsys, "run", "-m", "fd", "-d", "synthetic-squares:frames=4", "--out", str(tmp_path),
        "--executor", "dask://127.0.0.1:1",
    )  # fmt: skip
    assert code == 2 and "pip install 'spot-framework[dask]'" in err and "Traceback" not in err
    assert not list((tmp_path / "cells").glob("*.json"))  # nothing ran


def test_version_option_and_help_free_of_markup(capsys):
    from spot_framework import __version__

    code, out, _ = run_cli(capsys, "--version")
    assert code == 0 and out.strip() == f"spot-framework, version {__version__}"
    for command in ([], ["run"], ["tune"], ["evaluate"], ["report"], ["list"], ["dataset"]):
        code, out, _ = run_cli(capsys, *command, "--help")
        assert code == 0 and "``" not in out, command


def test_a_front_at_80_columns_keeps_its_objectives_whole(monkeypatch, capsys, tmp_path):
    from rich.console import Console

    from spot_framework.cli import display, tune

    for module in (display, tune):
        monkeypatch.setattr(module, "terminal", lambda stderr=False: Console(width=80))
    args = ["tune", "--method", "spot", "--datasets", "synthetic-squares:frames=6,size=64",
            "--strategy", "random", "--budget", "3", "--out", str(tmp_path)]  # fmt: skip
    code, out, _ = run_cli(capsys, *args)
    # the tables; the best configuration's override after them is one piece to paste
    front = out[out.index("Pareto front of") : out.index("best F1")]
    assert code == 0 and max(len(line) for line in front.splitlines()) <= 80
    header = front.splitlines()[2]
    for column in ("kp", "eps", "ko", "precision", "recall"):  # short knob names, all there
        assert column in header, column


def test_progress_outside_a_terminal_is_a_plain_line_now_and_then(capsys):
    from spot_framework.cli.display import ProgressLine

    with ProgressLine("samples", every=0.0) as bar:  # a line on every update
        bar.update(3, 10)
        bar.update(12, 10)  # more than the total (several sequences): the count alone
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[0].startswith("samples: 3/10 (30 %), 0m0")
    assert lines[1].startswith("samples: 12, 0m0") and lines[-1] == lines[1]
    with ProgressLine("samples") as bar:  # every 30 s: only the final line
        for done in range(1, 6):
            bar.update(done, 5)
    assert capsys.readouterr().err.strip().splitlines() == ["samples: 5/5 (100 %), 0m00s"]


def test_a_tune_in_a_log_reports_its_progress(capsys, tmp_path):
    code, out, err = run_cli(
        capsys,
        "tune", "--method", "fd", "--strategy", "grid", "--budget", "4",
        "-d", "synthetic-viso:frames=6,size=96", "--out", str(tmp_path / "t"),
    )  # fmt: skip
    assert code == 0, err
    assert "samples: 5/5 (100 %)" in err  # the defaults, then the budget's 4


def test_progress_says_what_is_left_and_the_note(capsys):
    from spot_framework.cli.display import ProgressLine

    with ProgressLine("samples", every=0.0) as bar:
        bar.update(5, 20, "best F1 so far 0.812")
    line = capsys.readouterr().err.strip().splitlines()[0]
    assert line.startswith("samples: 5/20 (25 %), 0m0")
    assert ", about 0m" in line and "left; best F1 so far 0.812" in line


def test_an_interrupted_tune_says_where_its_samples_are(monkeypatch, capsys, tmp_path):
    from spot_framework.tuning import tune as tune_module

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(tune_module, "tune_method", interrupted)
    out = tmp_path / "t"
    code, _, err = run_cli(capsys, "tune", "--method", "fd", "--out", str(out))
    assert code == 130
    assert f"rerun the same command with --out {out} to go on" in err
