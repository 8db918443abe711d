"""Opening a dataset from its spec string: the kind's loader, then what every kind
takes (a size estimate where none is declared, a window or lead of frames)."""

from __future__ import annotations

from typing import Any

from spot_framework.datasets.base import Dataset, DatasetSpec, has_ground_truth
from spot_framework.datasets.size import EstimatedSizeDataset
from spot_framework.datasets.window import WindowedDataset, parse_window
from spot_framework.errors import UsageError
from spot_framework.registry import get_catalogue
from spot_framework.specs import format_dataset


def open_dataset(text: str) -> Dataset:
    """Open a dataset from its spec string, e.g. ``"synthetic-viso:frames=60"``."""
    spec = DatasetSpec.parse(text)
    entry = get_catalogue().dataset(spec.kind)
    options = dict(spec.options)
    window = options.pop("window", None)  # every kind's: the first N scored frames
    lead = options.pop("lead", None)  # every kind's: N frames before the first scored
    given = options.get("object_size")
    auto = given is not None and given.strip().lower() == "auto"
    if auto:
        options["object_size"] = "0"  # no declared size (nor a kind's default) under it
    dataset: Any = entry.factory(spec.argument, options)
    if given is None or auto:
        # no size given: a sequence whose kind declares none has its size estimated
        # (object_size=0 keeps none; auto estimates over a kind's default too), from
        # the whole video's first frames whatever part of it a window keeps
        whole = {k: v for k, v in spec.options.items() if k not in ("window", "lead")}
        named = format_dataset(spec.kind, spec.argument, whole)
        dataset = EstimatedSizeDataset(dataset, named, undeclared_only=not auto)
    if window is not None or lead is not None:
        dataset = WindowedDataset(
            dataset,
            None if window is None else parse_window(text, window),
            None if lead is None else parse_window(text, lead, key="lead", least=0),
        )
    return dataset  # type: ignore[no-any-return]


def refuse_unlabelled(specs: list[str] | tuple[str, ...], command: str) -> None:
    """A usage error naming the first sequence of ``specs`` without ground truth:
    ``command`` (a tune, a study) scores every sample and would report zeros."""
    for spec in specs:
        for sequence in open_dataset(spec).sequences():
            if not has_ground_truth(sequence):
                raise UsageError(
                    f"{spec}: sequence {sequence.name!r} has no ground truth; {command} "
                    "scores every sample against it. Give a dataset with ground truth "
                    "(spot-bench run scores what it can and marks the rest unscored)"
                )
