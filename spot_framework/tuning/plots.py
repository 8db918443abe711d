"""The plots of a tune: each front as the staircase it dominates, recall on x for
precision and recall."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from spot_framework.files import save_figure


def _draw_front(axis: Any, front: np.ndarray, directions: Sequence[str], label: str) -> None:
    """The front's points joined as the boundary of what they dominate: a staircase
    (for precision and recall, the step curve whose area is the AP), not straight
    segments, which would pass through trade-offs that no configuration reaches."""
    order = np.argsort(front[:, 0], kind="stable")
    where = "pre" if directions[0] == "max" else "post"
    axis.step(front[order, 0], front[order, 1], where=where, c="tab:red", label=label)
    axis.scatter(front[:, 0], front[:, 1], s=28, c="tab:red", zorder=3)


def _recall_on_x(
    labels: Sequence[str], directions: Sequence[str], *arrays: np.ndarray
) -> tuple[list[str], list[str], list[np.ndarray]]:
    """Precision and recall are drawn with recall on x, as in the thesis's figures and
    ``run``'s precision-recall plot; any other objectives in their given order."""
    order = list(range(len(labels)))
    if list(labels[:2]) == ["precision", "recall"]:
        order[:2] = [1, 0]
    return (
        [labels[i] for i in order],
        [directions[i] for i in order],
        [a[:, order] if a.ndim == 2 and a.shape[1] == len(order) else a for a in arrays],
    )


def plot_front(
    path: Path,
    values: np.ndarray,
    front: np.ndarray,
    labels: Sequence[str],
    directions: Sequence[str],
    defaults: np.ndarray | None = None,
) -> None:
    """The samples and their front; ``defaults``, the method's defaults' objectives
    (one row), marked beside them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    marked = np.zeros((0, values.shape[1])) if defaults is None else defaults.reshape(1, -1)
    labels, directions, (values, front, marked) = _recall_on_x(
        labels, directions, values, front, marked
    )
    figure, axis = plt.subplots(figsize=(5.6 if values.shape[1] == 3 else 5, 4.5))
    if values.shape[1] == 3:
        # the first two objectives, the third as colour; the front (of all three)
        # outlined: projected, it is not a curve
        shown = axis.scatter(values[:, 0], values[:, 1], s=12, c=values[:, 2], label="samples")
        figure.colorbar(shown, ax=axis, label=labels[2])
        axis.scatter(
            front[:, 0],
            front[:, 1],
            s=40,
            facecolors="none",
            edgecolors="tab:red",
            label="Pareto front (all three)",
        )
    else:
        axis.scatter(values[:, 0], values[:, 1], s=10, c="0.6", label="samples")
        _draw_front(axis, front, directions, "Pareto front")
    if len(marked):
        axis.scatter(
            marked[:, 0], marked[:, 1], s=90, marker="*", c="tab:orange", label="defaults", zorder=5
        )
    if list(labels[:2]) == ["recall", "precision"] and len(values):
        # precision and recall: the sample of the best F1, named
        recall, precision = values[:, 0], values[:, 1]
        total = recall + precision
        f1 = np.divide(2 * recall * precision, total, out=np.zeros_like(total), where=total > 0)
        best = int(np.argmax(f1))
        axis.scatter([recall[best]], [precision[best]], s=70, facecolors="none", edgecolors="k")
        axis.annotate(
            f"best F1 {f1[best]:.3f}",
            (recall[best], precision[best]),
            xytext=(6, -12),
            textcoords="offset points",
            fontsize=8,
        )
    axis.set_xlabel(labels[0])
    axis.set_ylabel(labels[1])
    axis.legend()
    figure.tight_layout()
    save_figure(figure, path, dpi=110)
    plt.close(figure)


def plot_transfer(
    path: Path,
    values: np.ndarray,
    front: np.ndarray,
    transfer_rows: list[dict[str, Any]],
    target: str,
    labels: Sequence[str],
    directions: Sequence[str],
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels, directions, (values, front) = _recall_on_x(labels, directions, values, front)
    figure, axis = plt.subplots(figsize=(5, 4.5))
    axis.scatter(values[:, 0], values[:, 1], s=10, c="0.7", label="samples")
    _draw_front(axis, front, directions, "own front")
    sources = sorted({r["source"] for r in transfer_rows if r["target"] == target})
    for number, source in enumerate(sources):
        colour = f"C{number % 10}"
        mine = [r for r in transfer_rows if r["target"] == target and r["source"] == source]
        axis.scatter(
            [float(r[labels[0]]) for r in mine],
            [float(r[labels[1]]) for r in mine],
            marker="x",
            color=colour,
            label=f"front of {source}",
        )
    axis.set_xlabel(labels[0])
    axis.set_ylabel(labels[1])
    axis.set_title(f"on {target}")
    axis.legend(fontsize=7)
    figure.tight_layout()
    save_figure(figure, path, dpi=110)
    plt.close(figure)
