#!/usr/bin/env bash
# The sweep behind the spot defaults (benchmarks/results/accuracy.md): 12 configurations of
# (h, s, m) on the default synthetic scenes, each cell scored with the final objective.
cd "$(dirname "$0")/.."
M=""
for h in 5 6 8; do for s in 32 48; do for m in 9 15; do M="$M,spot:background.h=$h,background.s=$s,registration.history=$((h-1)),denoiser.m=$m"; done; done; done
M=${M#,}
COLUMNS=200 .venv/bin/spot-bench run --methods "$M" --json > "${1:-benchmarks/sweep_spot_defaults.json}"
