"""The built-in dataset kinds, registered through the entry point like any plugin."""

from __future__ import annotations

from spot_framework.datasets import synthetic
from spot_framework.hookspecs import hookimpl
from spot_framework.registry import DatasetRegistry


@hookimpl
def spot_register_datasets(registry: DatasetRegistry) -> None:
    registry.add(
        "synthetic-squares",
        synthetic.open_squares,
        description="low-contrast squares moving over a texture (small, for tests and demos)",
    )
