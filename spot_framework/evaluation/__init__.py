"""Scoring what another tool produced against a dataset: MOTChallenge result files
(:mod:`~spot_framework.evaluation.boxes`, ``spot-bench evaluate``) and folders of
foreground masks (:mod:`~spot_framework.evaluation.masks`, ``spot-bench evaluate
--masks``). Above both the datasets and the scorers: it opens the one and calls the
other, which know nothing of each other."""
