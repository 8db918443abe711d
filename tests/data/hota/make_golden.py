"""Produce TrackEval's own HOTA, CLEAR and identity numbers for the golden table, per
sequence and COMBINED (run once, outside the project).

This is not part of the test suite and is never imported by it. It was run as:

    python3 -m venv /tmp/te && /tmp/te/bin/pip install trackeval==1.3.0
    /tmp/te/bin/python tests/data/hota/make_golden.py > tests/data/hota/golden.json

(trackeval depends on opencv-python, which must never enter the project's own
environment; hence the throwaway one.) It reads MOTChallenge files with plain numpy,
builds TrackEval's per-sequence data dict (ids relabelled 0..n-1 per sequence, IoU
similarity from TrackEval's own ``_calculate_box_ious``) and calls each metric's
``eval_sequence``, then ``combine_sequences`` over all the cases for the COMBINED row
(what TrackEval prints for a benchmark). ``noisy_*.txt`` come from ``make_noisy.py``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from trackeval.datasets._base_dataset import _BaseDataset
from trackeval.metrics import CLEAR, HOTA, Identity

HERE = Path(__file__).parent
CASES = {
    "TUD-Campus": (
        HERE.parent / "motmetrics" / "TUD-Campus" / "gt.txt",
        HERE.parent / "motmetrics" / "TUD-Campus" / "test.txt",
    ),
    "TUD-Stadtmitte": (
        HERE.parent / "motmetrics" / "TUD-Stadtmitte" / "gt.txt",
        HERE.parent / "motmetrics" / "TUD-Stadtmitte" / "test.txt",
    ),
    "small-objects": (HERE / "small_gt.txt", HERE / "small_pred.txt"),
    "noisy": (HERE / "noisy_gt.txt", HERE / "noisy_pred.txt"),
}
CLEAR_FIELDS = ("MOTA", "MOTP", "CLR_TP", "CLR_FN", "CLR_FP", "IDSW", "MT", "PT", "ML", "Frag")
IDENTITY_FIELDS = ("IDF1", "IDP", "IDR", "IDTP", "IDFP", "IDFN")


def load(path: Path) -> np.ndarray:
    rows = np.loadtxt(path, delimiter=",", ndmin=2)
    return rows[rows[:, 6] != 0] if "gt" in path.name else rows


def data_dict(gt: np.ndarray, pred: np.ndarray) -> dict:
    frames = int(max(gt[:, 0].max(), pred[:, 0].max() if len(pred) else 0))
    gt_ids = {v: i for i, v in enumerate(np.unique(gt[:, 1]))}
    tr_ids = {v: i for i, v in enumerate(np.unique(pred[:, 1]))}
    data = {
        "num_timesteps": frames,
        "num_gt_ids": len(gt_ids),
        "num_tracker_ids": len(tr_ids),
        "gt_ids": [],
        "tracker_ids": [],
        "similarity_scores": [],
        "num_gt_dets": len(gt),
        "num_tracker_dets": len(pred),
    }
    for t in range(1, frames + 1):
        g = gt[gt[:, 0] == t]
        p = pred[pred[:, 0] == t]
        data["gt_ids"].append(np.array([gt_ids[v] for v in g[:, 1]], dtype=int))
        data["tracker_ids"].append(np.array([tr_ids[v] for v in p[:, 1]], dtype=int))
        data["similarity_scores"].append(
            _BaseDataset._calculate_box_ious(g[:, 2:6], p[:, 2:6], box_format="xywh")
        )
    return data


def figures(hota: dict, clear: dict, identity: dict) -> dict:
    row = {
        "HOTA": float(np.mean(hota["HOTA"])),
        "DetA": float(np.mean(hota["DetA"])),
        "AssA": float(np.mean(hota["AssA"])),
        "LocA": float(np.mean(hota["LocA"])),
        "HOTA(0)": float(hota["HOTA(0)"]),
    }
    row.update({k: float(clear[k]) for k in CLEAR_FIELDS})
    row.update({k: float(identity[k]) for k in IDENTITY_FIELDS})
    return row


def main() -> None:
    metrics = {
        "hota": HOTA(),
        "clear": CLEAR({"THRESHOLD": 0.5, "PRINT_CONFIG": False}),
        "identity": Identity({"THRESHOLD": 0.5, "PRINT_CONFIG": False}),
    }
    table = {}
    results: dict[str, dict] = {name: {} for name in metrics}
    for name, (gt_path, pred_path) in CASES.items():
        data = data_dict(load(gt_path), load(pred_path))
        for key, metric in metrics.items():
            results[key][name] = metric.eval_sequence(data)
        table[name] = figures(*(results[key][name] for key in metrics))
    combined = figures(*(metric.combine_sequences(results[key]) for key, metric in metrics.items()))
    print(
        json.dumps(
            {
                "produced_by": "trackeval 1.3.0: eval_sequence, then combine_sequences "
                "(CLEAR and Identity at THRESHOLD 0.5)",
                "sequences": table,
                "combined": combined,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
