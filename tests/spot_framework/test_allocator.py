"""The allocator setting makes freed frame buffers reusable (fewer page faults)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PROBE = """
import resource, sys
import numpy as np
from spot_framework.allocator import reuse_freed_memory
took = reuse_freed_memory()
np.ones((1024, 1024), np.uint8)  # warm up
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(40):
    a = np.ones((1024, 1024), np.uint8)  # a fresh 1 MiB frame buffer, freed at once
    b = a + 1
    del a, b
print(int(took), resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def probe(setting: str) -> tuple[bool, int]:
    env = {**os.environ, "SPOT_FRAMEWORK_MALLOC": setting}
    env.pop("MALLOC_MMAP_THRESHOLD_", None)
    env.pop("MALLOC_TRIM_THRESHOLD_", None)
    out = subprocess.run(
        [sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True
    ).stdout.split()
    return bool(int(out[0])), int(out[1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc malloc only")
def test_freed_frame_buffers_are_reused_instead_of_faulted_in_again():
    took, faults = probe("")
    if not took:
        pytest.skip("the C library has no mallopt (not glibc)")
    untouched, system_faults = probe("system")
    assert not untouched
    # 80 fresh 1 MiB buffers: 256 faults each when every one comes from mmap
    assert system_faults > 40 * 256
    assert faults < system_faults / 10
