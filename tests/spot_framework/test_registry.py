"""Plugin loading: entry points, duplicates, broken plugins, unknown names."""

from __future__ import annotations

import types
from typing import ClassVar

import pytest

from spot_framework import hookimpl
from spot_framework.errors import UnknownNameError
from spot_framework.registry import build_catalogue
from spot_framework.stages import EmptyConfig


def _denoiser(name: str) -> type:
    class Stage:
        """A pass-through denoiser for tests."""

        kind: ClassVar[str] = "denoiser"
        Config: ClassVar[type] = EmptyConfig

        def __init__(self, config: EmptyConfig) -> None:
            self.config = config

        def reset(self) -> None:
            pass

        def denoise(self, mask):
            return mask

    Stage.name = name
    return Stage


def _plugin(*stages: type) -> object:
    @hookimpl
    def spot_register_stages(registry):
        for stage in stages:
            registry.add(stage)

    return types.SimpleNamespace(spot_register_stages=spot_register_stages)


def test_installed_plugins_register_through_entry_points():
    catalogue = build_catalogue()
    assert not catalogue.broken, catalogue.broken
    assert {"spot_stages", "spot_baselines", "builtin_datasets", "generic_stages"} <= set(
        catalogue.plugins
    )
    assert catalogue.stage("background", "baseline.frame_difference").plugin == "spot_baselines"
    assert catalogue.stage("denoiser", "generic.morphology").plugin == "generic_stages"
    assert catalogue.method("fd").plugin == "spot_baselines"
    assert "spot_register_stages" in catalogue.plugins["spot_stages"].hooks


def test_duplicate_name_names_both_plugins_and_keeps_the_first():
    catalogue = build_catalogue(
        [("first", _plugin(_denoiser("test.same"))), ("second", _plugin(_denoiser("test.same")))],
        entry_points=False,
    )
    assert catalogue.stage("denoiser", "test.same").plugin == "first"
    message = catalogue.broken["second"]
    assert "'test.same'" in message and "'first'" in message and "'second'" in message


def test_duplicate_rejects_the_whole_second_plugin():
    catalogue = build_catalogue(
        [
            ("first", _plugin(_denoiser("test.same"))),
            ("second", _plugin(_denoiser("test.other"), _denoiser("test.same"))),
        ],
        entry_points=False,
    )
    with pytest.raises(UnknownNameError):
        catalogue.stage("denoiser", "test.other")


def test_plugin_raising_in_its_hook_is_reported_and_others_load():
    @hookimpl
    def spot_register_stages(registry):
        raise RuntimeError("boom")

    catalogue = build_catalogue(
        [
            ("bad", types.SimpleNamespace(spot_register_stages=spot_register_stages)),
            ("good", _plugin(_denoiser("test.good"))),
        ],
        entry_points=False,
    )
    assert "RuntimeError: boom" in catalogue.broken["bad"]
    assert catalogue.stage("denoiser", "test.good").plugin == "good"


def test_plugin_failing_to_import_is_reported_by_name(monkeypatch):
    import importlib.metadata as metadata

    real = metadata.entry_points

    def entry_points(**kwargs):
        found = list(real(**kwargs))
        if kwargs.get("group") == "spot_framework.plugins":
            found.append(
                metadata.EntryPoint("broken_one", "no_such_module_xyz", "spot_framework.plugins")
            )
        return found

    monkeypatch.setattr(metadata, "entry_points", entry_points)
    catalogue = build_catalogue()
    assert "broken_one" in catalogue.broken
    assert "no_such_module_xyz" in catalogue.broken["broken_one"]
    assert "ModuleNotFoundError" in catalogue.broken["broken_one"]
    # everything else still loads and runs
    assert catalogue.method("fd")
    assert catalogue.stage("background", "baseline.frame_difference")


def test_misspelt_hook_fails_check_pending():
    @hookimpl
    def spot_register_stagez(registry):
        pass

    catalogue = build_catalogue(
        [("typo", types.SimpleNamespace(spot_register_stagez=spot_register_stagez))],
        entry_points=False,
    )
    assert "spot_register_stagez" in catalogue.broken["typo"]


def test_unknown_stage_name_suggests_close_matches():
    catalogue = build_catalogue()
    with pytest.raises(UnknownNameError, match="did you mean 'generic.morphology'"):
        catalogue.stage("denoiser", "generic.morfology")
    with pytest.raises(UnknownNameError, match="unknown method 'fdd'.*'fd'"):
        catalogue.method("fdd")


def test_stage_class_is_checked_at_registration():
    bad = _denoiser("NoNamespace")
    catalogue = build_catalogue([("bad", _plugin(bad))], entry_points=False)
    assert "<namespace>.<name>" in catalogue.broken["bad"]


def test_autoload_can_be_disabled(monkeypatch):
    monkeypatch.setenv("SPOT_FRAMEWORK_DISABLE_PLUGIN_AUTOLOAD", "1")
    catalogue = build_catalogue()
    assert not catalogue.plugins


def test_a_plugin_calling_sys_exit_is_a_broken_plugin_like_any_other(monkeypatch, tmp_path):
    import importlib.metadata as metadata
    import sys

    (tmp_path / "exits_at_import.py").write_text("import sys\nsys.exit(3)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    real = metadata.entry_points

    def entry_points(**kwargs):
        found = list(real(**kwargs))
        if kwargs.get("group") == "spot_framework.plugins":
            found.append(metadata.EntryPoint("exits", "exits_at_import", "spot_framework.plugins"))
        return found

    @hookimpl
    def spot_register_stages(registry):
        sys.exit(4)

    monkeypatch.setattr(metadata, "entry_points", entry_points)
    catalogue = build_catalogue(
        [("exits_in_hook", types.SimpleNamespace(spot_register_stages=spot_register_stages))]
    )
    assert "SystemExit: 3" in catalogue.broken["exits"]
    assert "SystemExit: 4" in catalogue.broken["exits_in_hook"]
    assert catalogue.method("fd")  # the others load


def test_an_unknown_name_names_every_broken_plugin(monkeypatch):
    @hookimpl
    def spot_register_methods(registry):
        raise FileNotFoundError("fd_mymedian.toml")  # a method file left out of the wheel

    catalogue = build_catalogue(
        [("mymedian", types.SimpleNamespace(spot_register_methods=spot_register_methods))]
    )
    with pytest.raises(UnknownNameError) as caught:
        catalogue.method("fd-mymedian")
    message = str(caught.value)
    assert "unknown method 'fd-mymedian'" in message
    assert "broken plugins (not loaded): mymedian: FileNotFoundError: fd_mymedian.toml" in message


LAYERS = ["errors", "types", "stages", "hookspecs", "registry", "pipeline", "methods", "runner"]


@pytest.mark.slow
@pytest.mark.parametrize("module", LAYERS)
def test_the_core_imports_one_way(module, fresh_python):
    """Each core module, imported alone in a fresh interpreter, imports no module of a
    later layer; loading every plugin needs neither the method parser nor the pipeline."""
    code = f"""
import sys
import spot_framework.{module}
if "{module}" == "registry":
    from spot_framework.registry import build_catalogue
    assert not build_catalogue().broken
loaded = {{n.split(".")[1] for n in sys.modules if n.startswith("spot_framework.")}}
print(sorted(loaded))
"""
    loaded = set(eval(fresh_python(code).strip().splitlines()[-1]))  # noqa: S307
    later = set(LAYERS[LAYERS.index(module) + 1 :])
    assert loaded & later == set(), f"{module} imports {sorted(loaded & later)}"


def test_a_method_of_the_optional_bgslibrary_plugin_says_where_it_comes_from():
    from pathlib import Path

    from spot_framework.errors import UsageError
    from spot_framework.methods import load_method
    from spot_framework.registry import BGSLIBRARY_METHODS, get_catalogue

    folder = Path(__file__).parents[2] / "plugins/bgslibrary/src/spot_bgslibrary/methods"
    assert BGSLIBRARY_METHODS == {path.stem for path in folder.glob("*.toml")}
    if "subsense" in get_catalogue().methods:
        pytest.skip("the BGSLibrary plugin is installed here")
    with pytest.raises(UsageError, match="'subsense' comes from the optional BGSLibrary plugin"):
        load_method("subsense")
    with pytest.raises(UsageError, match="unknown method 'subsensex'"):
        load_method("subsensex")
