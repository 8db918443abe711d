"""BGSLibrary's background subtractors as spot-framework stages and methods.

Each algorithm runs in a worker process of its own (:mod:`spot_bgslibrary.worker`), so
that its crashes, its prints and its random state stay out of the host. This module
imports nothing: the worker starts with ``python -m spot_bgslibrary.worker``.
"""
