"""The particle filter on a cluttered configuration: the dense (T, P, R) arrays against
the overlapping pairs alone, on the same recorded detections, in one process.

Run:  .venv/bin/python benchmarks/bench_particle_filter.py [--frames 20]

The configuration is one a study met (spot-plus, no spread, gate 4, m 1, eps 8.5,
ko 1 on baboon-sway, about 1,900 regions a frame); its sample took 216 s. Both ways
must give the same tracks (asserted).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from spot_framework.datasets.scenes import FamilyDataset, FamilyOptions
from spot_framework.methods import load_method
from spot_framework.pipeline import Pipeline
from spot_stages import particle_filter as module
from spot_stages.particle_filter import ParticleFilter, ParticleFilterConfig

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--frames", type=int, default=20)
frames = parser.parse_args().frames
ds = FamilyDataset(FamilyOptions(frames=frames, seeds=1, split="report", kinds="baboon-sway"))
(seq,) = list(ds.sequences())
over = {
    "background.gate": 4,
    "background.h": 5,
    "background.s": 160,
    "background.spread_rate": 0.0,
    "denoiser.eps": 8.5,
    "denoiser.m": 1,
    "denoiser.ko": 1,
    "preprocessor.kp": 5,
}
method = load_method("spot-plus", over)
inputs = []
for res in Pipeline(method).run(seq.frames()):
    inputs.append((res.detections, res.motion))
print("regions per frame, median", int(np.median([len(d) for d, _ in inputs])))
results = {}
for name, limit in (("dense arrays", 10**15), ("overlapping pairs", module.DENSE_LIMIT)):
    module.DENSE_LIMIT = limit
    tracker = ParticleFilter(ParticleFilterConfig())
    start = time.perf_counter()
    results[name] = [tracker.associate(d, m) for d, m in inputs]
    print(f"{name}: {(time.perf_counter() - start) / len(inputs) * 1000:.1f} ms per frame")
dense, sparse = results.values()
assert all(
    np.array_equal(a.xyxy, b.xyxy) and np.array_equal(a.ids, b.ids)
    for a, b in zip(dense, sparse, strict=True)
)
print("tracks identical")
