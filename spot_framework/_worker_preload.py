"""Imported once by the fork server, so that every pool worker starts warm.

The fork server survives only an ImportError from its preload: any other exception
would kill it, and every pool would then report broken workers with no cause. So a
failed warm-up is reported and skipped; each worker then imports what it needs
itself, and an error that persists surfaces there, in the cell that meets it.
"""

from __future__ import annotations

import sys

try:
    import cv2  # noqa: F401
    import numpy  # noqa: F401
    import scipy.optimize  # noqa: F401  (scoring's matching; imported lazily elsewhere)

    import spot_framework.runner  # noqa: F401
    import spot_framework.scoring.sequence  # noqa: F401
    from spot_framework.registry import get_catalogue

    get_catalogue()  # plugin discovery and import
except Exception as error:  # the fork server must outlive a failed warm-up
    print(
        f"spot-bench: warming up the pool's workers failed ({type(error).__name__}: {error});"
        " each worker imports on its own instead",
        file=sys.stderr,
    )
