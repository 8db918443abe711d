"""Scores: the thesis's detection objectives, pooled per sequence and dataset."""

from spot_framework.scoring.detection import (
    PROTOCOLS,
    DetectionCounts,
    count_frame,
    parse_protocol,
)

__all__ = ["PROTOCOLS", "DetectionCounts", "count_frame", "parse_protocol"]
