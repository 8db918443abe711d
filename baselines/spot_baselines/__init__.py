"""Baseline background models, their associators and their method files.

Registered through the ``spot_baselines`` entry point, like any third-party plugin.
"""
