"""The generic stages every method can use: the identity of each kind, grayscale,
morphology, connected components and an IoU tracker.

They are part of the core, registered through its own entry point as any plugin's
stages are (``generic.*``), so that a method made of baseline stages resolves
without Spot's plugin installed.
"""
