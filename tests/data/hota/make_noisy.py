"""Write ``noisy_gt.txt`` and ``noisy_pred.txt``: a hard case for CLEAR and identity.

Run once with the project's own environment (numpy only):

    .venv/bin/python tests/data/hota/make_noisy.py

Eight small objects over 60 frames; the predictions jitter, swap ids, break tracks into
fragments (new ids), merge two objects into one box, skip whole frames, and add short
false tracks with ids of their own: many more predicted ids than objects, as a noisy
detector gives.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
rng = np.random.default_rng(20261217)
FRAMES, OBJECTS = 60, 8
gt_rows, pred_rows = [], []
start = rng.uniform(20, 200, size=(OBJECTS, 2))
velocity = rng.uniform(-2, 2, size=(OBJECTS, 2))
size = rng.integers(4, 10, size=(OBJECTS, 2))
next_id = 100
track_of = {k: k + 1 for k in range(OBJECTS)}
for t in range(1, FRAMES + 1):
    centres = start + velocity * t
    if t in (17, 18, 40):  # no predictions at all in these frames
        skip = True
    else:
        skip = False
    for k in range(OBJECTS):
        if (k == 3 and 25 <= t < 35) or (k == 6 and t < 8):
            continue  # object 3 leaves for a while; object 6 enters late
        x, y = centres[k] - size[k] / 2
        gt_rows.append((t, k + 1, x, y, size[k][0], size[k][1]))
        if skip or rng.random() < 0.15:
            continue  # a miss
        if rng.random() < 0.05:  # a fragment: the track goes on under a new id
            track_of[k] = next_id
            next_id += 1
        jitter = rng.normal(0, 0.8, size=2)
        pred_rows.append((t, track_of[k], x + jitter[0], y + jitter[1], size[k][0], size[k][1]))
    if t == 30:  # two tracks swap their ids
        track_of[0], track_of[1] = track_of[1], track_of[0]
    if 45 <= t < 50:  # one box over objects 4 and 5
        lo = np.minimum(centres[4], centres[5]) - 5
        hi = np.maximum(centres[4], centres[5]) + 5
        pred_rows.append((t, 900, lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1]))
    if not skip:
        for _ in range(rng.poisson(3)):  # short false tracks, each an id of its own
            x, y = rng.uniform(0, 240, size=2)
            pred_rows.append((t, next_id, x, y, 6, 6))
            next_id += 1


def write(path: Path, rows: list[tuple[float, ...]]) -> None:
    lines = [f"{f},{i},{x:.2f},{y:.2f},{w:.2f},{h:.2f},1,-1,-1,-1" for f, i, x, y, w, h in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


write(HERE / "noisy_gt.txt", gt_rows)
write(HERE / "noisy_pred.txt", pred_rows)
