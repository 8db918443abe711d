"""Datasets: the sequence API, the built-in synthetic scenes and the loaders."""

from spot_framework.datasets.base import Dataset, DatasetSpec, GroundTruth, Sequence
from spot_framework.datasets.opening import open_dataset

__all__ = ["Dataset", "DatasetSpec", "GroundTruth", "Sequence", "open_dataset"]
