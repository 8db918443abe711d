"""Methods as data: TOML shape, stage configs, [space], overrides."""

from __future__ import annotations

import pytest

from spot_framework import create_stage, load_method
from spot_framework.errors import ConfigError, UnknownNameError
from spot_framework.methods import parse_overrides, read_method_file, space_grid

GOOD = """\
name = "mine"
description = "frame differencing, tuned"

[preprocessor]
use = "generic.gray"

[background]
use = "baseline.frame_difference"
threshold = 30

[space]
"background.threshold" = { min = 10, max = 30, step = 10 }
"background.k" = [1, 2]
"""


def write(tmp_path, text, name="method.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_registered_method_resolves_with_identity_defaults():
    method = load_method("fd")
    assert method.stage("background").entry.name == "baseline.frame_difference"
    assert method.stage("registration").entry.name == "generic.identity"
    assert method.stage("background").config.threshold == 10


def test_method_file_round_trips_and_space_grid(tmp_path):
    method = load_method(write(tmp_path, GOOD))
    assert method.stage("background").config.threshold == 30
    assert space_grid(method) == [
        {"background.threshold": t, "background.k": k} for t in (10, 20, 30) for k in (1, 2)
    ]
    again = load_method(write(tmp_path, method.spec.to_toml(), "again.toml"))
    assert again.digest() == method.digest()


def test_the_space_grid_is_made_on_demand_in_itertools_order():
    import itertools

    import numpy as np

    from spot_framework.methods import SpaceGrid
    from spot_framework.tuning.explorers import knob_features

    keys = ["a.x", "b.y", "c.z"]
    grids = [[1, 2, 3], ["open", "close"], [0.5, 1.5, 2.5, 3.5]]
    grid = SpaceGrid(keys, grids)
    listed = [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*grids)]
    assert len(grid) == 24 and list(grid) == listed and grid == listed
    assert grid[7] == listed[7] and grid[-1] == listed[-1] and grid[3:20:4] == listed[3:20:4]
    with pytest.raises(IndexError):
        grid[24]
    # the features read from the knobs' grids are those of the listed dicts (a
    # categorical knob by its sorted distinct values), in any order of the keys
    for order in (keys, ["c.z", "a.x"]):
        np.testing.assert_array_equal(knob_features(grid, order), knob_features(listed, order))
    assert len(space_grid(load_method("spot-plus"))) == 1_512_000  # not 1,512,000 dicts


def test_malformed_toml_names_file_and_line(tmp_path):
    path = write(tmp_path, 'name = "x"\n[background]\nuse = "baseline.frame_difference"\nk = \n')
    with pytest.raises(ConfigError, match=r"method\.toml: not valid TOML.*line 4"):
        read_method_file(path)


def test_unknown_field_names_file_line_stage_and_field(tmp_path):
    text = GOOD.replace("threshold = 30", "threshold = 30\nthreshhold = 3")
    with pytest.raises(ConfigError) as error:
        load_method(write(tmp_path, text))
    message = str(error.value)
    assert "method.toml:10:" in message
    assert "'baseline.frame_difference'" in message
    assert "unknown field 'threshhold'" in message
    assert "did you mean 'threshold'" in message


def test_out_of_range_value_names_the_field_and_value(tmp_path):
    text = GOOD.replace("threshold = 30", "threshold = 999")
    with pytest.raises(ConfigError) as error:
        load_method(write(tmp_path, text))
    message = str(error.value)
    assert "method.toml:9:" in message
    assert "field 'threshold'" in message and "999" in message


def test_a_bad_override_is_named_as_the_override_not_as_the_files_line(tmp_path):
    path = write(tmp_path, GOOD)
    with pytest.raises(ConfigError) as error:
        load_method(f"{path}:background.threshold=999")
    message = str(error.value)
    assert message.startswith("override background.threshold: ") and "999" in message
    assert "method.toml:9" not in message  # the file says 30 there, which is fine
    # the file's own fields still point at their lines
    bad = write(tmp_path, GOOD.replace("threshold = 30", "threshold = 999"), "bad.toml")
    with pytest.raises(ConfigError, match=r"bad\.toml:9: "):
        load_method(f"{bad}:preprocessor.use=generic.gray")


def test_unknown_stage_in_a_method_lists_close_matches(tmp_path):
    text = GOOD.replace('use = "baseline.frame_difference"', 'use = "baseline.frame_diference"')
    with pytest.raises(ConfigError, match="did you mean 'baseline.frame_difference'"):
        load_method(write(tmp_path, text))


def test_unknown_top_level_key_and_missing_use(tmp_path):
    with pytest.raises(ConfigError, match="unknown top-level key 'denoise'"):
        load_method(write(tmp_path, 'name = "x"\n[denoise]\nuse = "generic.identity"\n'))
    with pytest.raises(ConfigError, match=r"method\.toml:2: \[background\] needs use"):
        load_method(write(tmp_path, 'name = "x"\n[background]\nthreshold = 3\n'))


def test_space_key_must_be_a_real_field_with_a_valid_range(tmp_path):
    bad_field = GOOD.replace('"background.k" = [1, 2]', '"background.kk" = [1, 2]')
    with pytest.raises(ConfigError, match=r"method\.toml:13:.*has no field 'kk'"):
        load_method(write(tmp_path, bad_field))
    bad_range = GOOD.replace("max = 30", "max = 300")
    with pytest.raises(ConfigError, match=r"value 260 is outside the field's valid values"):
        load_method(write(tmp_path, bad_range))
    inverted = GOOD.replace("min = 10, max = 30", "min = 30, max = 10")
    with pytest.raises(ConfigError, match="below min"):
        load_method(write(tmp_path, inverted))


def test_inline_overrides_are_typed_and_validated():
    method = load_method("fd:background.threshold=40,denoiser.kernel=5")
    assert method.stage("background").config.threshold == 40
    assert method.stage("denoiser").config.kernel == 5
    assert load_method("fd", {"background.k": 2}).stage("background").config.k == 2
    assert parse_overrides("a.b=2.5,c.d=true,e.f=word") == {"a.b": 2.5, "c.d": True, "e.f": "word"}


def test_a_name_longer_than_a_file_name_is_still_a_method_spec():
    # Path(text).exists() raises for a name no file system can hold (ENAMETOOLONG)
    overrides = ",".join(["background.threshold=40"] * 60)  # > 255 characters
    assert load_method(f"fd:{overrides}").stage("background").config.threshold == 40
    with pytest.raises(UnknownNameError, match="unknown method"):
        load_method("x" * 300)


def test_override_of_a_missing_field_is_an_error_with_a_hint():
    with pytest.raises(ConfigError, match="has no field 'treshold'; did you mean 'threshold'"):
        load_method("fd:background.treshold=40")
    with pytest.raises(ConfigError, match="unknown stage kind 'backgrond'"):
        load_method("fd", {"backgrond.threshold": 3})
    with pytest.raises(ConfigError, match="field 'kernel'.*must be odd"):
        load_method("fd", {"denoiser.kernel": 4})


def test_override_can_swap_a_stage():
    method = load_method("fd", {"denoiser.use": "generic.identity"})
    assert method.stage("denoiser").entry.name == "generic.identity"


def test_digest_changes_with_config_only():
    base = load_method("fd")
    assert base.digest() == load_method("fd").digest()
    assert base.digest() != load_method("fd", {"background.threshold": 16}).digest()


def test_create_stage_validates():
    stage = create_stage("denoiser", "generic.morphology", kernel=5)
    assert stage.config.kernel == 5
    with pytest.raises(ConfigError, match="field 'kernel'"):
        create_stage("denoiser", "generic.morphology", kernel=0)
    with pytest.raises(ConfigError, match="Extra inputs are not permitted"):
        create_stage("denoiser", "generic.morphology", colour="red")
    with pytest.raises(UnknownNameError):
        create_stage("denoiser", "generic.nothing")


def test_the_space_example_of_the_tuning_docs_is_what_it_says(tmp_path):
    from pathlib import Path

    text = (Path(__file__).parents[2] / "docs" / "tuning.md").read_text(encoding="utf-8")
    section = text.split("## The design space of a method", 1)[1]
    example = section.split("```toml\n", 1)[1].split("```", 1)[0]
    base = GOOD.split("[space]")[0] + '[denoiser]\nuse = "generic.morphology"\n\n'
    method = load_method(write(tmp_path, base + example))
    grid = space_grid(method)
    assert len(grid) == 12  # "here 4 x 3 = 12 configurations"
    assert sorted({c["background.threshold"] for c in grid}) == [10, 20, 30, 40]
    assert sorted({c["denoiser.kernel"] for c in grid}) == [3, 5, 7]


def test_an_override_may_name_a_field_with_digits():
    from spot_framework.methods import parse_overrides

    assert parse_overrides("background.dist2_threshold=100,denoiser.kernel=3") == {
        "background.dist2_threshold": 100,
        "denoiser.kernel": 3,
    }
    method = load_method("knn:background.dist2_threshold=100")
    assert method.resolved_spec().stages["background"].config["dist2_threshold"] == 100


def test_a_background_reading_motion_further_back_than_registered_is_refused(tmp_path):
    # h = 9 reads 8 frames back; the registration keeps 7
    with pytest.raises(ConfigError, match=r"override background.h: .*8 frames back.*estimates 7"):
        load_method("spot:background.h=9")
    assert load_method("spot:background.h=9,registration.history=8").stage("background")
    # in the [space] too: every configuration is checked, not the defaults alone, and
    # the one named is the worst (the largest reach back: raising to it covers all)
    text = (
        'name = "short"\n[preprocessor]\nuse = "spot.blur_gray"\n'
        '[registration]\nuse = "spot.homography"\nhistory = 5\n'
        '[background]\nuse = "spot.history"\nh = 6\n'
        '[space]\n"background.h" = { min = 3, max = 8, step = 1 }\n'
    )
    (tmp_path / "short.toml").write_text(text)
    worst = r"short.toml:\d+: .*\[space\] \{'background.h': 8\}.*7 frames back.*estimates 5"
    with pytest.raises(ConfigError, match=worst):
        load_method(tmp_path / "short.toml")
    # a method that passed is not walked again; one that failed is refused every time
    with pytest.raises(ConfigError, match=worst):
        load_method(tmp_path / "short.toml")


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::UserWarning")  # spot-wide's eps < 1 corner warns
def test_every_registered_method_registers_every_lag_its_window_reads():
    from spot_framework.registry import get_catalogue

    for name in get_catalogue().methods:
        method = load_method(name)  # the loader's check, defaults and [space]
        background = method.stage("background")
        needed = getattr(background.entry.cls, "motion_lags", None)
        if needed is None:
            continue
        served = method.stage("registration").entry.cls.motion_lags_served
        grid = space_grid(method)
        for config in grid[:: max(1, len(grid) // 50)]:  # a spread of the space
            variant = method.with_overrides(config)
            lags = needed(variant.stage("background").config)
            assert served(variant.stage("registration").config) >= lags, (name, config)


def test_every_shipped_methods_space_holds_its_defaults():
    from spot_framework.registry import get_catalogue
    from spot_framework.tuning.tune import default_configuration

    for name in get_catalogue().methods:
        method = load_method(name)
        defaults = default_configuration(method, list(method.spec.space))
        outside = {k: v for k, v in defaults.items() if v not in method.spec.space[k].grid()}
        assert outside == {}, name


def test_a_named_space_is_explored_instead_of_the_default_one(tmp_path):
    from spot_framework.errors import UsageError
    from spot_framework.methods import read_method_file, space_size

    spot = load_method("spot")
    thesis = spot.with_space("thesis")  # Table 3.1: s 5, 7, 9
    assert space_size(thesis) == 14400 and space_size(spot) == 19200
    assert thesis.spec.space["background.s"].grid() == [5, 7, 9]
    with pytest.raises(UsageError, match="has no space 'wide' \\(its spaces: thesis\\)"):
        spot.with_space("wide")
    # written out and read back, the named spaces come along
    path = tmp_path / "spot.toml"
    path.write_text(spot.resolved_spec().to_toml())
    assert read_method_file(path).spaces.keys() == {"thesis"}
    # a named space is checked as [space] is, and the error names its table
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'name = "bad"\n[background]\nuse = "baseline.frame_difference"\n'
        '[spaces.loose]\n"background.threshold" = [10, 900]\n'
    )
    with pytest.raises(ConfigError, match=r"\[spaces.loose\] 'background.threshold': value 900"):
        load_method(str(bad))


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::UserWarning")  # spot-wide's eps < 1 corner warns
def test_overrides_validate_what_they_touch_and_give_what_a_full_resolution_gives():
    from spot_framework.methods import resolve
    from spot_framework.registry import get_catalogue

    for name in get_catalogue().methods:
        method = load_method(name)
        grid = space_grid(method)
        configs = [grid[i] for i in range(0, len(grid), max(1, len(grid) // 5))]
        scaled = [method.scaled_values(size) for size in (3.0, 24.0, 120.0)]
        for overrides in [*configs, *(s for s in scaled if s)]:
            fast = method.with_overrides(overrides)
            full = resolve(method.spec.with_overrides(overrides))
            assert fast.stages == full.stages, (name, overrides)
            assert fast.spec == full.spec and fast.digest() == full.digest()
    # an invalid value is refused as a full resolution refuses it, naming the override
    with pytest.raises(ConfigError, match=r"override denoiser.kernel: .*denoiser"):
        load_method("mog2").with_overrides({"denoiser.kernel": -3})
