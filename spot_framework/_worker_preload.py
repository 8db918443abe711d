"""Imported once by the fork server, so that every pool worker starts warm."""

from __future__ import annotations

import cv2  # noqa: F401
import numpy  # noqa: F401
import scipy.optimize  # noqa: F401  (scoring's matching; imported lazily elsewhere)

import spot_framework.runner  # noqa: F401
import spot_framework.scoring.sequence  # noqa: F401
from spot_framework.allocator import reuse_freed_memory
from spot_framework.registry import get_catalogue

reuse_freed_memory()
get_catalogue()  # plugin discovery and import
