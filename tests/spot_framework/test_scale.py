"""The scale prior: a method's ``[scale]`` values follow the object size a dataset
declares; explicit values stay absolute; nothing is read from the ground truth."""

from __future__ import annotations

import pytest

from spot_framework.bench import run_cell
from spot_framework.datasets import open_dataset
from spot_framework.datasets.base import VISO_OBJECT_SIZE
from spot_framework.errors import ConfigError
from spot_framework.methods import load_method, read_method_file
from spot_framework.tuning.grid import evaluate_shared

METHOD = """name = "scaled"
[preprocessor]
use = "generic.gray"
[background]
use = "baseline.frame_difference"
threshold = 20
[denoiser]
use = "spot.dbscan"
eps = 1.5
m = 5
ko = 5
[regions]
use = "generic.components"
min_area = 3
[associator]
use = "generic.iou"
[scale]
reference = 6
lengths = ["denoiser.eps", "denoiser.ko"]
areas = ["denoiser.m", "regions.min_area"]
"""


@pytest.fixture
def scaled(tmp_path):
    path = tmp_path / "scaled.toml"
    path.write_text(METHOD)
    return str(path)


def test_lengths_follow_the_size_and_areas_its_square(scaled):
    method = load_method(scaled)
    assert method.scaled_values(None) == {}  # no size declared: the values as written
    assert method.scaled_values(6.0) == {
        "denoiser.eps": 1.5, "denoiser.ko": 5, "denoiser.m": 5, "regions.min_area": 3
    }  # fmt: skip
    # four times the reference: eps x 4, ko x 4 to the nearest odd side (half up), areas x 16
    assert method.scaled_values(24.0) == {
        "denoiser.eps": 6.0, "denoiser.ko": 21, "denoiser.m": 80, "regions.min_area": 48
    }  # fmt: skip
    tiny = method.scaled_values(0.6)  # kept within the fields' bounds
    assert tiny["denoiser.m"] == 1 and tiny["regions.min_area"] == 1 and tiny["denoiser.ko"] == 1
    assert tiny["denoiser.eps"] == pytest.approx(0.15)
    assert method.scaled_values(1000.0)["denoiser.ko"] == 51  # the field's largest, odd


def test_scaling_twice_is_scaling_once_and_an_override_is_absolute(scaled):
    method = load_method(scaled)
    once = method.at_scale(24.0)
    assert once.stage("denoiser").config.eps == 6.0
    assert once.at_scale(24.0).stage("denoiser").config.eps == 6.0  # not 24
    given = load_method(scaled, {"denoiser.eps": 2.0})  # what the user asked for
    assert given.at_scale(24.0).stage("denoiser").config.eps == 2.0
    assert given.at_scale(24.0).stage("denoiser").config.m == 80  # the rest still scale
    swapped = load_method(scaled, {"denoiser.use": "generic.morphology"})
    assert swapped.scaled_values(24.0) == {"regions.min_area": 48}  # its fields are others


def test_the_scale_tables_own_values_are_for_its_reference_and_the_stages_for_no_size(
    tmp_path,
):
    path = tmp_path / "own.toml"
    path.write_text(METHOD.replace("[scale]\n", '[scale]\nvalues = { "denoiser.eps" = 3.0 }\n'))
    method = load_method(str(path))
    assert method.stage("denoiser").config.eps == 1.5  # no size declared: the stage's own
    assert method.scaled_values(6.0)["denoiser.eps"] == 3.0  # the [scale]'s, at reference
    assert method.scaled_values(12.0)["denoiser.eps"] == 6.0
    assert method.scaled_values(12.0)["denoiser.m"] == 20  # no value of its own: the stage's
    again = tmp_path / "again.toml"
    again.write_text(method.resolved_spec().to_toml())
    assert read_method_file(again).scale == method.spec.scale
    given = load_method(str(path), {"denoiser.eps": 2.0})
    assert "denoiser.eps" not in given.scaled_values(12.0)  # given: absolute
    assert given.stage("denoiser").config.eps == 2.0


def test_the_scale_table_round_trips_and_is_part_of_the_digest(scaled, tmp_path):
    method = load_method(scaled)
    again = tmp_path / "again.toml"
    again.write_text(method.resolved_spec().to_toml())
    assert read_method_file(again).scale == method.spec.scale
    other = tmp_path / "other.toml"
    other.write_text(METHOD.replace("reference = 6", "reference = 12"))
    assert load_method(str(other)).digest() != method.digest()


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ('reference = 0\nlengths = ["denoiser.eps"]', "[scale] reference: Input should be greater"),
        ('reference = 6\nlengths = ["denoiser.epsilon"]', "'spot.dbscan' has no field 'epsilon'"),
        ('reference = 6\nlengths = ["denoiser.backend"]', "only numbers scale"),
        ('reference = 6\nlengths = ["eps"]', "entries are '<kind>.<field>'"),
        ('reference = 6\nvalues = { "denoiser.eps" = 2 }', "not one of the [scale]'s lengths"),
        (
            'reference = 6\nlengths = ["denoiser.m"]\nvalues = { "denoiser.m" = 2.5 }',
            "m is a whole number, not 2.5",
        ),
        (
            'reference = 6\nlengths = ["denoiser.eps"]\nvalues = { "denoiser.eps" = -1 }',
            "-1 is not a valid eps",
        ),
    ],
)
def test_a_wrong_scale_table_is_named(tmp_path, table, message):
    path = tmp_path / "bad.toml"
    path.write_text(METHOD[: METHOD.index("[scale]")] + "[scale]\n" + table + "\n")
    with pytest.raises(ConfigError, match=r"bad\.toml:\d+: .*" + message.replace("[", r"\[")):
        load_method(str(path))


def test_each_dataset_kind_declares_its_objects_size(tmp_path):
    def size(spec):
        return next(iter(open_dataset(spec).sequences())).object_size

    assert size("synthetic-viso:frames=2,size=64") == 6.2
    assert size("synthetic-baboon:frames=2,size=64") == 24.0
    assert size("synthetic-squares:frames=2,size=64,side=9") == 9.0
    assert size("synthetic-viso:frames=2,size=64,object_size=8") == 8.0
    assert size("synthetic-viso:frames=2,size=64,object_size=0") is None  # none: as written
    family = open_dataset("synthetic-family:frames=2,size=64,seeds=1,kinds=viso-faint+baboon-sway")
    assert [s.object_size for s in family.sequences()] == [6.2, 24.0]
    from spot_framework.cli import main

    main(["dataset", "make", "viso:frames=3,size=64", "--out", str(tmp_path / "v")])
    assert size(f"viso:{tmp_path / 'v'}") == VISO_OBJECT_SIZE  # the real VISO boxes' median
    # a plain MOTChallenge folder declares none: estimated from its frames (3: too few)
    assert size(f"mot:{tmp_path / 'v'}") is None
    assert size(f"mot:{tmp_path / 'v'}:object_size=30") == 30.0


@pytest.mark.slow
def test_a_run_and_a_tune_score_the_scaled_method(scaled):
    (sequence,) = open_dataset("synthetic-squares:frames=12,size=64,squares=2,side=12").sequences()
    method = load_method(scaled)
    cell = run_cell(method, sequence, dataset="squares")
    values = {"denoiser.eps": 3.0, "denoiser.ko": 11, "denoiser.m": 20, "regions.min_area": 12}
    assert cell.scaled == {"object_size": 12.0, "source": "the squares' side", "values": values}
    by_hand = run_cell(method.with_overrides(cell.scaled["values"]), sequence, dataset="squares")
    assert by_hand.scaled is None  # every value given: nothing left to scale
    assert (cell.scores["tp"], cell.scores["fp"], cell.scores["fn"]) == (
        by_hand.scores["tp"],
        by_hand.scores["fp"],
        by_hand.scores["fn"],
    )
    (plain,) = open_dataset(
        "synthetic-squares:frames=12,size=64,squares=2,side=12,object_size=0"
    ).sequences()
    unscaled = run_cell(method, plain, dataset="squares")
    assert unscaled.scaled is None
    assert (unscaled.scores["tp"], unscaled.scores["fp"], unscaled.scores["fn"]) != (
        cell.scores["tp"],
        cell.scores["fp"],
        cell.scores["fn"],
    )
    (tuned,) = evaluate_shared(method, [{}], sequence)  # a tune's sample 0, the defaults
    assert (tuned.tp, tuned.fp, tuned.fn) == (
        cell.scores["tp"],
        cell.scores["fp"],
        cell.scores["fn"],
    )


def test_list_says_which_values_follow_the_objects_size(capsys):
    import json

    from spot_framework.cli import main

    main(["list", "--json"])
    methods = {m["name"]: m for m in json.loads(capsys.readouterr().out)["methods"]}
    assert methods["spot-plus"]["scale"]["lengths"] == ["denoiser.eps", "denoiser.ko", "denoiser.m"]
    assert methods["mog2"]["scale"]["areas"] == ["regions.min_area"]
    assert methods["spot"]["scale"] is None  # the thesis's reading: absolute values


def test_where_the_object_size_comes_from_is_said_in_the_row_and_a_kinds_default_announced(
    tmp_path,
):
    import warnings

    from spot_framework.bench import run_cell
    from spot_framework.cli import main
    from spot_framework.datasets import open_dataset
    from spot_framework.datasets.base import ObjectSizeWarning
    from spot_framework.methods import load_method

    main(["dataset", "make", "viso:frames=4,size=64", "--out", str(tmp_path / "v")])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        (sequence,) = open_dataset(f"viso:{tmp_path / 'v'}").sequences()
    said = [w for w in caught if issubclass(w.category, ObjectSizeWarning)]
    assert len(said) == 1 and "taken as 5.3 px (VISO's cars" in str(said[0].message)
    assert sequence.object_size_source == "viso's default (VISO's cars)"
    row = run_cell(load_method("mog2"), sequence, dataset="v").as_row()
    assert row["scaled"]["object_size"] == 5.3
    assert row["scaled"]["source"] == "viso's default (VISO's cars)"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        (given,) = open_dataset(f"viso:{tmp_path / 'v'}:object_size=12").sequences()
    assert not [w for w in caught if issubclass(w.category, ObjectSizeWarning)]
    assert given.object_size_source == "given"
    (none,) = open_dataset(f"viso:{tmp_path / 'v'}:object_size=0").sequences()
    assert none.object_size is None and none.object_size_source is None


@pytest.mark.slow
def test_a_tunes_and_a_studys_defaults_are_the_method_a_run_gives(tmp_path):
    # spot-plus's [space] holds the denoiser values its [scale] scales: the defaults'
    # sample leaves them to the scale (set, they would be absolute: the unscaled 4.5)
    from spot_framework.jobs import Execution
    from spot_framework.tuning.settings import ExplorerSettings, StudySettings
    from spot_framework.tuning.study import run_study
    from spot_framework.tuning.tune import tune_method

    spec = "synthetic-squares:frames=12,size=64,squares=2,side=12"
    method = load_method("spot-plus")
    (sequence,) = open_dataset(spec).sequences()
    run = run_cell(method, sequence, dataset=spec)
    assert run.scaled["values"]["denoiser.eps"] == 3.0  # 1.5 for 6 px, at 12 px
    unscaled = run_cell(method.with_overrides({"denoiser.eps": 4.5}), sequence, dataset=spec)
    assert unscaled.scores["f1"] != run.scores["f1"]  # the case tells the two apart
    summary = tune_method(
        method, [spec], out=tmp_path / "tune", explorer=ExplorerSettings("random", "1", 0)
    )
    defaults = summary["sequences"][sequence.name]["defaults"]
    assert "denoiser.eps" not in defaults["configuration"]
    assert defaults["scaled"] == ["denoiser.eps", "denoiser.ko", "denoiser.m"]
    assert defaults["f1"] == pytest.approx(run.scores["f1"])
    study = run_study(
        [method], [spec], out=tmp_path / "study", design=StudySettings(1, "random"),
        execution=Execution("local", 1),
    )  # fmt: skip
    (row,) = study["rows"]
    assert row["default_f1"] == pytest.approx(run.scores["f1"])
