"""tools/gpu_check.sh on a machine without a GPU (lavapipe only): it says so, checks lavapipe
and prints its row in the table. (--quick: one test of each kind and tiny benchmarks.)"""
from __future__ import annotations

import os
import subprocess

import linktrack

from conftest import REPO


def test_gpu_check_prints_the_lavapipe_row(sample_dir):
    devices = linktrack._core.vulkan_devices()
    if any(d["type"] != "cpu" for d in devices):
        import pytest
        pytest.skip("this machine has a GPU: the script's no-GPU path is not what it would run")
    p = subprocess.run(["bash", os.path.join(REPO, "tools", "gpu_check.sh"), "--no-build", "--quick"], cwd=REPO,
                       capture_output=True, text=True, timeout=300)
    out = p.stdout
    assert p.returncode == 0, out + p.stderr
    assert "no GPU found" in out
    summary = out.split("== summary", 1)[1]
    rows = [line for line in summary.splitlines() if line.startswith("llvmpipe")]
    assert len(rows) == 1, summary
    cells = rows[0].split()
    assert "passed" in cells and "OK" in cells, rows[0]
    # engine ms, upload, dispatch, readback, track ms, fps: numbers; the in-view success a percentage
    numbers = [float(c) for c in cells if c.replace(".", "", 1).isdigit()]
    assert len(numbers) >= 6 and all(n > 0 for n in numbers[:1]), rows[0]
    assert cells[-1].endswith("%"), rows[0]
