"""Tuning: the fronts as drawn."""

from __future__ import annotations

import numpy as np
import pytest

from spot_framework.tuning import plots as plots_module

PARTIAL_GRID = "ignore:--strategy grid with a budget"


# the tests cut grids short to stay small; the warning that says so is tested below
pytestmark = pytest.mark.filterwarnings(PARTIAL_GRID)


@pytest.mark.parametrize(
    ("directions", "corner"),
    [(["max", "max"], (0.4, 0.4)), (["min", "min"], (0.9, 0.9))],
)
def test_the_plotted_front_is_the_boundary_of_what_it_dominates(directions, corner):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots()
    front = np.array([[0.9, 0.4], [0.4, 0.9]])  # unsorted on purpose
    plots_module._draw_front(axis, front, directions, "front")
    path = axis.lines[0].get_path()  # the staircase as drawn, its steps spelled out
    plt.close(figure)
    vertices = [tuple(v) for v in path.vertices]
    # between two points, the corner of the region they dominate: maximised, down
    # from the first then across (the step curve of AP); minimised, across then down
    assert vertices == [(0.4, 0.9), corner, (0.9, 0.4)]


def test_precision_recall_fronts_are_drawn_with_recall_on_x():
    samples = np.array([[0.9, 0.2], [0.5, 0.7]])  # (precision, recall)
    labels, directions, (drawn,) = plots_module._recall_on_x(
        ["precision", "recall"], ["max", "max"], samples
    )
    assert labels == ["recall", "precision"] and drawn.tolist() == [[0.2, 0.9], [0.7, 0.5]]
    other, _, (same,) = plots_module._recall_on_x(["time", "error"], ["min", "min"], samples)
    assert other == ["time", "error"] and same.tolist() == samples.tolist()
