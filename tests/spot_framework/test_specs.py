"""The one grammar of specs: lists, method overrides, dataset specs, sweeps."""

from __future__ import annotations

import pytest

from spot_framework.errors import UsageError
from spot_framework.specs import (
    parse_dataset,
    parse_sweep,
    split_overrides,
    split_specs,
    with_option,
)


def test_a_list_keeps_each_specs_own_options():
    text = "spot,fd:background.threshold=20,background.k=3,synthetic-viso:frames=30,size=64"
    assert split_specs(text) == [
        "spot",
        "fd:background.threshold=20,background.k=3",
        "synthetic-viso:frames=30,size=64",
    ]


def test_a_list_value_is_never_split_at_its_commas():
    text = 'fd:denoiser.operations=["open","close"],background.threshold=20,mog2'
    assert split_specs(text) == [
        'fd:denoiser.operations=["open","close"],background.threshold=20',
        "mog2",
    ]


def test_overrides_split_before_each_key_and_keep_commas_in_values():
    assert split_overrides("background.s=48,denoiser.eps=2.5") == [
        "background.s=48",
        "denoiser.eps=2.5",
    ]
    assert split_overrides("regions.sizes=[1,2],background.k=3") == [
        "regions.sizes=[1,2]",
        "background.k=3",
    ]


def test_a_dataset_spec_has_a_kind_an_argument_and_options():
    assert parse_dataset("synthetic-viso") == ("synthetic-viso", None, {})
    assert parse_dataset("mot:/data/MOT17/train") == ("mot", "/data/MOT17/train", {})
    assert parse_dataset("viso:/d/VISO:videos=thesis,step=2") == (
        "viso",
        "/d/VISO",
        {"videos": "thesis", "step": "2"},
    )
    assert parse_dataset("synthetic-viso:frames=8") == ("synthetic-viso", None, {"frames": "8"})
    with pytest.raises(UsageError, match="missing the kind"):
        parse_dataset(":frames=8")
    with pytest.raises(UsageError, match="option 'x' must be key=value"):
        parse_dataset("synthetic-viso:frames=8,x")


def test_a_sweep_adds_each_value_as_an_option():
    assert parse_sweep("contrast=0.4,0.7") == ("contrast", ["0.4", "0.7"])
    assert with_option("synthetic-viso", "contrast", "0.4") == "synthetic-viso:contrast=0.4"
    assert with_option("synthetic-viso:frames=8", "seed", "2") == "synthetic-viso:frames=8,seed=2"
    assert with_option("mot:/data/a", "step", "2") == "mot:/data/a:step=2"
    for text in ("contrast", "=1,2", "contrast="):
        with pytest.raises(UsageError, match="write KEY=V1,V2"):
            parse_sweep(text)
