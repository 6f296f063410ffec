"""``linktrack demo``: the README's first command runs this."""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from . import _core


def _find_sample() -> str | None:
    here = os.path.dirname(os.path.abspath(__file__))
    for base in (os.getcwd(), here):
        for up in range(5):
            cand = os.path.join(base, *([".."] * up), "..", "shared", "data", "sample-snake8")
            if os.path.isfile(os.path.join(cand, "sequence.json")):
                return os.path.normpath(cand)
    return None


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    name = _core.vulkan_selftest("")
    print(f"Vulkan compute self-test passed on {name}")
    path = args.sequence or _find_sample()
    if path is None:
        print("no demo sequence found (pass --sequence DIR)")
        return 1
    seq = _core.Sequence.open(path)
    print(f"sequence {seq.dir}: {seq.frames} frames at {seq.fps:g} fps, camera {seq.camera}")
    for link in seq.arm.links:
        m = link.mesh
        print(f"  {link.name:<8} {len(m.triangles):5d} triangles {len(m.segment_table()['dihedral_deg']):5d} segments"
              f"  diameter {1000 * m.diameter:6.1f} mm")
    gt = seq.ground_truth
    if gt is not None:
        step = np.array([np.linalg.norm(np.diff(v[:, :3, 3], axis=0), axis=1).mean() for v in gt.values()])
        print(f"mean link motion per frame in the ground truth: {1000 * step.mean():.2f} mm")
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the built-in demo end to end")
    p.add_argument("--sequence", help="sequence folder (default: the built-in demo)")
    p.set_defaults(func=run)
