"""``spot-bench study``: equal budgets, held-out choices blind to the held-out truth,
resumption, the report's numbers, sweeps."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from spot_framework.bench import run_cell
from spot_framework.cli import cli, main
from spot_framework.datasets import open_dataset
from spot_framework.datasets.stats import export_viso
from spot_framework.errors import UsageError
from spot_framework.jobs import Execution
from spot_framework.methods import load_method, space_grid
from spot_framework.tuning import evaluator as evaluator_module
from spot_framework.tuning import study as study_module
from spot_framework.tuning.log import config_key
from spot_framework.tuning.settings import StudySettings
from spot_framework.tuning.study import choose_heldout, run_study, sweep_specs

SMALL = "synthetic-viso:frames=12,size=96,sequences=3"


def _study(out: Path, datasets=(SMALL,), methods=("fd", "mog2"), budget=3, **options):
    design = StudySettings(
        budget,
        options.pop("strategy", "random"),
        tuple(options.pop("sweeps", ())),
        options.pop("seed", 0),
    )
    execution = Execution(options.pop("executor", "local"), options.pop("jobs", 1))
    assert not options, options
    return run_study(
        [load_method(m) for m in methods],
        list(datasets),
        out=out,
        design=design,
        execution=execution,
    )


def test_choose_heldout_ignores_the_held_out_sequence():
    f1 = {
        "defaults": {"a": 0.2, "b": 0.2, "c": 0.2},
        "x": {"a": 0.9, "b": 0.1, "c": 0.1},  # found on a, great on a only
        "y": {"a": 0.0, "b": 0.5, "c": 0.6},  # found on b
    }
    candidates = {"defaults": ["defaults"], "x": ["a"], "y": ["b"]}
    assert choose_heldout(f1, candidates, ["a", "b", "c"], "a") == "y"
    assert choose_heldout(f1, candidates, ["a", "b", "c"], "b") == "x"  # 0.5 on a and c
    # whatever the held-out sequence's own scores, the choice stays
    for value in (0.0, 1.0):
        changed = {c: {**s, "a": value} for c, s in f1.items()}
        assert choose_heldout(changed, candidates, ["a", "b", "c"], "a") == "y"
    # a configuration that another sequence's tune found too stays a candidate
    only_c = {"defaults": ["defaults"], "x": ["c"], "y": ["b"]}
    assert choose_heldout(f1, only_c, ["a", "b", "c"], "c") == "y"
    shared = {"defaults": ["defaults"], "x": ["a", "c"], "y": ["b"]}
    assert choose_heldout(f1, shared, ["a", "b", "c"], "c") == "x"
    assert choose_heldout(f1, {"defaults": ["defaults"]}, ["a"], "a") is None


@pytest.mark.slow
def test_corrupting_a_sequences_truth_leaves_its_held_out_choice(tmp_path):
    sequences = list(open_dataset(SMALL).sequences())
    for sequence in sequences:
        export_viso(sequence, tmp_path / "data" / sequence.name, quality=95)
    clean = _study(tmp_path / "clean", datasets=[f"mot:{tmp_path / 'data'}"], methods=["fd"])
    # shift every box of the first sequence off its car: its own scores change, the
    # configuration chosen for it without it must not
    gt = tmp_path / "data" / sequences[0].name / "gt" / "gt.txt"
    rows = [line.split(",") for line in gt.read_text().splitlines()]
    for row in rows:
        row[2] = str(float(row[2]) + 12.0)
    gt.write_text("\n".join(",".join(row) for row in rows) + "\n")
    corrupt = _study(tmp_path / "corrupt", datasets=[f"mot:{tmp_path / 'data'}"], methods=["fd"])
    first = sequences[0].name
    before = next(r for r in clean["rows"] if r["sequence"] == first)
    after = next(r for r in corrupt["rows"] if r["sequence"] == first)
    assert after["heldout_configuration"] == before["heldout_configuration"]
    assert after["heldout_from"] == before["heldout_from"]
    assert after["default_f1"] != before["default_f1"]  # its truth did change


@pytest.mark.slow
def test_every_method_gets_the_same_budget_and_a_resumed_study_recomputes_nothing(
    tmp_path, monkeypatch
):
    study = _study(tmp_path, methods=["fd", "mog2", "sigma-delta"], budget=5)
    assert study["meta"]["budgets"] == {"fd": 5, "mog2": 5, "sigma-delta": 5}
    # tuned: the best of the samples and the defaults, never below the defaults
    assert all(r["best_f1"] >= r["default_f1"] for r in study["rows"])
    for method in ("fd", "mog2", "sigma-delta"):
        folders = list((tmp_path / "tunes" / method).iterdir())
        assert len(folders) == 1
        lines = (folders[0] / "samples.csv").read_text().splitlines()
        assert len(lines) - 1 == (1 + 5) * 3  # the defaults and 5 samples, 3 sequences
    calls = []
    original = evaluator_module._timed_scores
    monkeypatch.setattr(
        evaluator_module,
        "_timed_scores",
        lambda *a, **k: calls.append(1) or original(*a, **k),
    )
    runs = []
    monkeypatch.setattr(study_module, "_track_job", lambda *a: runs.append(a) or {})
    again = _study(tmp_path, methods=["fd", "mog2", "sigma-delta"], budget=5)
    assert calls == [] and runs == []  # no sample, no full run
    assert again["rows"] == study["rows"]


@pytest.mark.slow
def test_tracking_scores_come_from_full_runs_of_the_chosen_configurations(tmp_path):
    study = _study(tmp_path, methods=["fd"], budget=4)
    folder = next((tmp_path / "tunes" / "fd").iterdir())
    kept = json.loads((folder / "study-tracks.json").read_text())
    for row in study["rows"]:
        for role in ("default", "best", "heldout"):
            assert 0 <= row[f"{role}_hota"] <= 1
            assert row[f"{role}_mota"] is None or row[f"{role}_mota"] <= 1  # None: no objects
        # a full run's F1 is the tune's F1 of the same configuration: one scorer
        best = kept[config_key(row["sequence"], row["best_configuration"])]
        assert best["f1"] == pytest.approx(row["best_f1"], abs=1e-12)
        assert best["hota"] == row["best_hota"]
    assert any(row["best_hota"] != row["default_hota"] for row in study["rows"])
    report = (tmp_path / "report.md").read_text()
    line = study["datasets"][0]
    expected = " | ".join(f"{line[k]:.3f}" for k in ("default_hota", "heldout_hota", "best_hota"))
    assert expected in report


@pytest.mark.slow
def test_a_budget_over_the_space_runs_the_whole_grid_and_zero_scores_defaults(tmp_path):
    whole = _study(tmp_path / "a", methods=["fd"], budget=10_000)
    assert whole["meta"]["budgets"]["fd"] == len(space_grid(load_method("fd")))
    defaults = _study(tmp_path / "b", methods=["fd"], budget=0)
    assert not (tmp_path / "b" / "fronts.png").exists()  # no tune, no front
    row = defaults["rows"][0]
    assert row["best_f1"] is None and row["ap"] is None and row["default_f1"] is not None
    # held-out with no tunes: the defaults are the only candidate
    assert {r["heldout_from"] for r in defaults["rows"]} == {"defaults"}
    assert [r["heldout_f1"] for r in defaults["rows"]] == [
        r["default_f1"] for r in defaults["rows"]
    ]


@pytest.mark.slow
def test_the_report_shows_the_numbers_of_study_json_and_is_rebuilt_from_it(tmp_path):
    study = _study(tmp_path, methods=["fd", "mog2"])
    report = (tmp_path / "report.md").read_text()
    for line in study["datasets"]:
        expected = [f"{line[k]:.3f}" for k in ("default_f1", "heldout_f1", "best_f1", "map")]
        low, high = line["heldout_f1_interval"]
        assert low <= line["heldout_f1"] <= high
        expected.insert(2, f"{low:.3f}-{high:.3f}")
        row = next(r for r in report.splitlines() if r.startswith(f"| {line['method']} | `"))
        assert row.strip("| ").split(" | ")[3:8] == expected
    # the two methods, ranked by held-out F1, and what the paired bootstrap says of it
    (comparison,) = study["comparisons"]
    heldout = {line["method"]: line["heldout_f1"] for line in study["datasets"]}
    assert heldout[comparison["method"]] >= heldout[comparison["over"]]
    verdict = "supported" if comparison["supported"] else "cannot be told apart"
    assert f"| {comparison['share']:.3f} | {verdict} |" in report
    for row in study["rows"]:
        assert f"| {row['sequence']} | {row['default_f1']:.3f} |" in report
    assert (tmp_path / "study.png").stat().st_size > 0
    # every method's front on each sequence, from the tunes' fronts, in one figure
    assert (tmp_path / "fronts.png").stat().st_size > 0 and "(fronts.png)" in report
    # report.html: the same numbers, sortable, its two figures embedded
    page = (tmp_path / "report.html").read_text()
    assert page.count('<table class="sortable">') == 3 and "table.sortable th" in page
    assert page.count('src="data:image/png;base64,') == 3 and "http" not in page
    # cost beside accuracy: each method's time per frame and tuning time, and the front
    assert (tmp_path / "cost.png").stat().st_size > 0 and "(cost.png)" in report
    for line in study["datasets"]:
        assert line["ms_per_frame"] > 0 and line["tune_seconds"] > 0
        assert f"| {line['ms_per_frame']:.2f} | {line['tune_seconds']:.1f} |" in report
    for line in study["datasets"]:
        assert f'<td data-value="{line["heldout_f1"]!r}">{line["heldout_f1"]:.3f}</td>' in page
    html_page = page
    (tmp_path / "report.md").unlink()
    (tmp_path / "report.html").unlink()
    result = CliRunner().invoke(cli, ["report", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "report.md").read_text() == report
    assert (tmp_path / "report.html").read_text() == html_page
    assert json.loads((tmp_path / "study.json").read_text())["rows"] == study["rows"]


@pytest.mark.slow
def test_a_sweep_gives_one_dataset_line_per_value(tmp_path):
    study = _study(tmp_path, methods=["fd"], budget=2, sweeps=["contrast=0.5,1.0", "noise=2"])
    lines = [(d["sweep_key"], d["sweep_value"]) for d in study["datasets"]]
    assert lines == [("contrast", "0.5"), ("contrast", "1.0"), ("noise", "2")]
    report = (tmp_path / "report.md").read_text()
    assert "## Sweeps" in report
    # one figure per swept option (F1 and HOTA; defaults, held-out, tuned), in the report
    for key in ("contrast", "noise"):
        assert (tmp_path / f"sweep-{key}.png").stat().st_size > 0
        assert f"](sweep-{key}.png)" in report
    assert "| fd | contrast | 0.5 |" in report
    assert sweep_specs(["synthetic-viso"], ["contrast=0.5"]) == [
        ("synthetic-viso:contrast=0.5", "contrast", "0.5")
    ]
    assert sweep_specs(["mot:/data"], ["x=1"])[0][0] == "mot:/data:x=1"
    with pytest.raises(UsageError, match="KEY=V1,V2"):
        sweep_specs(["synthetic-viso"], ["contrast"])


@pytest.mark.slow
def test_study_cli_prints_held_out_first_and_refuses_bad_input(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the default output folder is under the working directory

    def run(*args: str) -> tuple[int, str]:
        try:
            main(list(args))
        except SystemExit as exit_:
            captured = capsys.readouterr()
            return int(exit_.code or 0), captured.out + captured.err
        captured = capsys.readouterr()
        return 0, captured.out + captured.err

    code, output = run(
        "study", "-m", "fd", "-d", SMALL, "--budget", "2", "--pool", "7", "--out",
        str(tmp_path / "s"),
    )  # fmt: skip
    assert code == 0, output
    assert "held-out F1" in output
    assert "study: " in output  # the progress line a log gets
    document = json.loads((tmp_path / "s" / "study.json").read_text())
    assert np.isfinite(document["rows"][0]["default_f1"])
    assert document["meta"]["pool"] == 7
    summaries = list((tmp_path / "s" / "tunes").rglob("summary.json"))  # it reached the tune
    assert summaries and all(json.loads(p.read_text())["pool"] == 7 for p in summaries)
    code, output = run("study", "-m", "fd,fd", "-d", SMALL, "--out", str(tmp_path / "t"))
    assert code == 2 and "twice" in output
    code, output = run("study", "-m", "fd", "--budget", "-1")
    assert code == 2
    code, output = run("study", "-m", "fd", "-d", SMALL, "--sweep", "contrast")
    assert code == 2 and "KEY=V1,V2" in output
    assert not (tmp_path / "spot-results").exists()  # refused before anything is written


def test_a_space_too_large_to_list_is_refused_before_any_memory_goes(tmp_path, monkeypatch):
    from spot_framework import methods as methods_module
    from spot_framework import spaces as spaces_module

    # fd's space has 12 x 3 x 3 = 108 configurations: over a limit of 100 it is refused
    monkeypatch.setattr(spaces_module, "SPACE_LIMIT", 100)
    fd = load_method("fd")
    assert methods_module.space_size(fd) == 108
    with pytest.raises(UsageError, match="108 configurations, more than the 100 a tune"):
        methods_module.space_grid(fd)
    with pytest.raises(UsageError, match="coarsen its steps"):
        _study(tmp_path, methods=["fd"], budget=2)
    monkeypatch.undo()
    for name in ("spot", "spot-wide", "spot-plus"):  # the shipped spaces can be listed
        assert methods_module.space_size(load_method(name)) <= spaces_module.SPACE_LIMIT


@pytest.mark.slow
def test_a_study_on_dask_gives_the_rows_of_a_study_on_a_pool(tmp_path):
    distributed = pytest.importorskip("distributed")
    pool = _study(tmp_path / "pool", methods=["fd"], budget=3, executor="process", jobs=2)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        address = f"dask://{cluster.scheduler_address}"
        dask = _study(tmp_path / "dask", methods=["fd"], budget=3, executor=address, jobs=2)

    def untimed(rows: list[dict]) -> list[dict]:  # a run's time is the machine's
        return [{k: v for k, v in r.items() if k != "default_ms_per_frame"} for r in rows]

    assert untimed(dask["rows"]) == untimed(pool["rows"])
    assert all(r["heldout_hota"] is not None for r in dask["rows"])


@pytest.mark.slow
def test_held_out_across_groups_never_sees_the_reported_groups_truth(tmp_path):
    other = "synthetic-viso:frames=12,size=128,sequences=2,seed=7"
    for sequence in open_dataset(other).sequences():
        export_viso(sequence, tmp_path / "data" / sequence.name, quality=95)
    reported = f"mot:{tmp_path / 'data'}"
    groups = (("synthetic", SMALL), ("real", reported))

    def grouped(out: Path) -> dict:
        design = StudySettings(2, "random", (), 0, groups=groups)
        return run_study(
            [load_method("fd")], [SMALL, reported], out=out, design=design,
            execution=Execution("local", 1),
        )  # fmt: skip

    clean = grouped(tmp_path / "clean")
    # the real group's boxes moved off their cars: its scores change, the configuration
    # chosen for it (on the synthetic group) must not
    for gt in (tmp_path / "data").glob("*/gt/gt.txt"):
        rows = [line.split(",") for line in gt.read_text().splitlines()]
        for row in rows:
            row[2] = str(float(row[2]) + 12.0)
        gt.write_text("\n".join(",".join(row) for row in rows) + "\n")
    corrupt = grouped(tmp_path / "corrupt")

    def line(study: dict, group: str) -> dict:
        return next(g for g in study["groups"] if g["group"] == group)

    before, after = line(clean, "real"), line(corrupt, "real")
    assert before["chosen_on"] == ["synthetic"] and before["sequences"] == 2
    assert after["configuration"] == before["configuration"]
    assert after["found_by"] == before["found_by"] != "real"
    assert after["chosen_on_f1"] == before["chosen_on_f1"]
    real_rows = [r for r in corrupt["rows"] if r["group"] == "real"]
    assert [r["default_f1"] for r in real_rows] != [
        r["default_f1"] for r in clean["rows"] if r["group"] == "real"
    ]  # its truth did change
    # each row's figure is the chosen configuration's own score on that sequence
    assert after["heldout_f1"] == pytest.approx(np.mean([r["group_heldout_f1"] for r in real_rows]))
    report = (tmp_path / "corrupt" / "report.md").read_text()
    assert "## Held out across groups" in report and "| fd | real | synthetic | 2 |" in report


def test_groups_are_checked_before_any_work():
    fd = [load_method("fd")]
    with pytest.raises(UsageError, match="two groups or more"):
        study_module.check_study_options(
            fd, ["a", "b"], budget=1, strategy="grid", groups=(("x", "a"), ("x", "b"))
        )
    with pytest.raises(UsageError, match="b has none"):
        study_module.check_study_options(
            fd, ["a", "b"], budget=1, strategy="grid", groups=(("x", "a"),)
        )
    with pytest.raises(UsageError, match="not one of the study's --datasets"):
        study_module.check_study_options(
            fd, ["a", "b"], budget=1, strategy="grid", groups=(("x", "a"), ("y", "c"))
        )
    with pytest.raises(UsageError, match="in two groups"):
        study_module.check_study_options(
            fd, ["a", "b"], budget=1, strategy="grid", groups=(("x", "a"), ("y", "a"), ("y", "b"))
        )


def test_the_cost_front_keeps_what_nothing_beats_on_both_accuracy_and_time():
    from spot_framework.tuning.study_report import cost_front

    lines = [
        {"method": m, "dataset": "d", "heldout_f1": f1, "ms_per_frame": ms}
        for m, f1, ms in (("fast", 0.4, 1.0), ("good", 0.8, 10.0), ("worse", 0.3, 5.0),
                          ("tie", 0.8, 10.0), ("slow", 0.7, 20.0))
    ]  # fmt: skip
    lines.append({"method": "other", "dataset": "e", "heldout_f1": 0.1, "ms_per_frame": 99.0})
    assert cost_front(lines) == {("fast", "d"), ("good", "d"), ("tie", "d"), ("other", "e")}


@pytest.mark.slow
def test_a_tune_window_chooses_on_the_first_frames_and_reports_full_runs(tmp_path):
    for sequence in open_dataset("synthetic-viso:frames=24,size=128,sequences=2").sequences():
        export_viso(sequence, tmp_path / "data" / sequence.name, quality=95)
    spec = f"mot:{tmp_path / 'data'}"

    def windowed(out: Path) -> dict:
        design = StudySettings(2, "random", (), 0, tune_window=10)
        return run_study(
            [load_method("fd")], [spec], out=out, design=design, execution=Execution("local", 1)
        )

    clean = windowed(tmp_path / "clean")
    assert clean["meta"]["tune_window"] == 10
    # the tune's cost is the windowed tune's, reported under the dataset given
    (line,) = clean["datasets"]
    assert line["dataset"] == spec and line["tune_seconds"] > 0
    for row in clean["rows"]:
        assert row["dataset"] == spec and row["tuned_on"] == f"{spec}:window=10"
        # the figure is the chosen configuration's full run on the whole video
        (sequence,) = [s for s in open_dataset(spec).sequences() if s.name == row["sequence"]]
        method = load_method("fd").with_overrides(row["heldout_configuration"])
        assert run_cell(method, sequence, dataset=spec).scores["f1"] == pytest.approx(
            row["heldout_f1"]
        )
    # the boxes after the window moved off their cars: the full runs' figures change,
    # the choices (made on the window) do not
    for gt in (tmp_path / "data").glob("*/gt/gt.txt"):
        rows = [line.split(",") for line in gt.read_text().splitlines()]
        for row in rows:
            if int(row[0]) > 10:
                row[2] = str(float(row[2]) + 12.0)
        gt.write_text("\n".join(",".join(row) for row in rows) + "\n")
    corrupt = windowed(tmp_path / "corrupt")
    for before, after in zip(clean["rows"], corrupt["rows"], strict=True):
        assert after["heldout_configuration"] == before["heldout_configuration"]
        assert after["best_configuration"] == before["best_configuration"]
        assert after["default_f1_window"] == before["default_f1_window"]
    assert [r["default_f1"] for r in corrupt["rows"]] != [r["default_f1"] for r in clean["rows"]]
    assert (
        "**Tune window**: of each video, tunes and choices saw only its first 10"
        in (tmp_path / "corrupt" / "report.md").read_text()
    )
