"""Identity stages: what a method gets for every kind it leaves unset."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from spot_framework.generic.components import components_to_boxes
from spot_framework.stages import EmptyConfig, StageKind
from spot_framework.types import (
    BoolArray,
    Detections,
    Foreground,
    ImageArray,
    Motion,
    Tracks,
)


class _Identity:
    name: ClassVar[str] = "generic.identity"
    kind: ClassVar[StageKind]
    Config: ClassVar[type[EmptyConfig]] = EmptyConfig

    def __init__(self, config: EmptyConfig | None = None) -> None:
        self.config = config or EmptyConfig()

    def reset(self) -> None:
        """Nothing to forget."""


class IdentityPreprocessor(_Identity):
    """Pass the image through unchanged."""

    kind = "preprocessor"

    def preprocess(self, image: ImageArray) -> ImageArray:
        return image


class IdentityRegistration(_Identity):
    """Assume a still camera: no motion estimated, every earlier frame maps by identity."""

    kind = "registration"

    def register(self, image: ImageArray) -> Motion:
        return Motion.empty()


class IdentityBackground(_Identity):
    """Treat the (preprocessed) image as the mask: every non-zero pixel is foreground."""

    kind = "background"

    def apply(self, image: ImageArray, motion: Motion) -> Foreground:
        mask = image != 0 if image.ndim == 2 else np.any(image != 0, axis=2)
        return Foreground.from_mask(mask)


class IdentityDenoiser(_Identity):
    """Pass the mask through unchanged."""

    kind = "denoiser"

    def denoise(self, mask: BoolArray) -> BoolArray:
        return mask


class IdentityRegions(_Identity):
    """Each 8-connected blob of the mask becomes one box, unfiltered."""

    kind = "regions"

    def extract(self, mask: BoolArray) -> Detections:
        return components_to_boxes(mask, connectivity=8)


class IdentityAssociator(_Identity):
    """No tracking: every detection is its own one-frame track with a fresh id."""

    kind = "associator"

    def __init__(self, config: EmptyConfig | None = None) -> None:
        super().__init__(config)
        self._next_id = 1

    def reset(self) -> None:
        self._next_id = 1

    def associate(self, detections: Detections, motion: Motion) -> Tracks:
        count = len(detections)
        ids = np.arange(self._next_id, self._next_id + count, dtype=np.int64)
        self._next_id += count
        return Tracks(detections.xyxy, ids)


IDENTITY_STAGES = (
    IdentityPreprocessor,
    IdentityRegistration,
    IdentityBackground,
    IdentityDenoiser,
    IdentityRegions,
    IdentityAssociator,
)
