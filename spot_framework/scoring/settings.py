"""How a run is scored, as one object: the protocol, the size limit, the MOT threshold.

Its :meth:`Scoring.key` is what cell keys, manifests and a merged report's grouping
use, so that results scored one way are never taken for results scored another.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from spot_framework.scoring.detection import parse_protocol
from spot_framework.scoring.sequence import parse_mot_threshold

ANY_OVERLAP = 1e-7
"""The MOT threshold ``any``: any overlap is a match (TrackEval's own epsilon)."""


@dataclass(frozen=True)
class Scoring:
    """``protocol`` (final, problem1, problem2, iou:T, distance:D); ``max_size``, the
    largest box counted by problem2 and final (``None``: each sequence's own);
    ``mot_threshold``, the IoU of a MOT match."""

    protocol: str = "final"
    max_size: float | None = None
    mot_threshold: float = ANY_OVERLAP

    @classmethod
    def parse(
        cls, protocol: str = "final", max_size: float | None = None, mot_threshold: str = "any"
    ) -> Scoring:
        """From the command line's words (a usage error names what is wrong)."""
        return cls(parse_protocol(protocol), max_size, parse_mot_threshold(mot_threshold))

    def key(self) -> list[Any]:
        """What a score depends on besides the method and the sequence (JSON-able)."""
        return [self.protocol, self.max_size, self.mot_threshold]

    def as_meta(self) -> dict[str, Any]:
        """The fields of a results document's ``meta``."""
        return {
            "protocol": self.protocol,
            "max_size": self.max_size,
            "mot_threshold": self.mot_threshold,
        }
