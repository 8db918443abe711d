"""Spot's stages and the generic ones, registered through the ``spot_stages`` entry point.

Generic stages (``generic.*``): identity for every kind, grayscale, morphology,
connected components, a greedy IoU associator. Spot's stages (``spot.*``) follow the
thesis (Crutchfield, UCSD 2023), Chapter 2.
"""
