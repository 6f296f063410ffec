"""How far one sequence's result moves under rounding-level changes (`linktrack bench spread`).

The tracker takes discrete decisions every frame (the grid's best, a
re-acquisition's jump, which chain-fit start wins), so a change of the
inputs at the float-rounding level can flip one and send a run elsewhere:
on the shared sample the in-view success ranged over 80-95 % this way. One
run of one sequence is then one draw; this bench makes several. Each copy
rewrites the arm's meshes with their vertices multiplied by a factor f (as
float32) and the link's `scale` divided by f, so the geometry moves by about
1e-7 of its size and nothing else changes (images, poses and ground truth are
the original files, referred to by absolute paths).
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile

import numpy as np

from .. import _core
from ..armgen import write_binary_stl


def perturbation_factors(runs: int) -> list[float]:
    """The mesh factors of `runs` copies: 1 (the sequence as given), then 1.1, 1.2, ..."""
    return [1.0] + [round(1.0 + 0.1 * k, 1) for k in range(1, runs)]


def perturbed_copy(seq_dir: str, factor: float, out_dir: str) -> str:
    """A sequence folder in out_dir whose arm's meshes are scaled by `factor` and their `scale` by 1/factor."""
    seq_dir = os.path.abspath(seq_dir)
    seq_json = os.path.join(seq_dir, "sequence.json")
    with open(seq_json) as f:
        meta = json.load(f)
    arm_json = os.path.join(seq_dir, meta["arm"])
    with open(arm_json) as f:
        arm_meta = json.load(f)
    arm = _core.Arm.from_json(arm_json)
    loaded = {link.name: link for link in arm.links}
    os.makedirs(os.path.join(out_dir, "arm", "meshes"), exist_ok=True)
    for i, entry in enumerate(arm_meta["links"]):
        link = loaded[entry["name"]]
        mesh_file = os.path.join("meshes", f"{i:02d}.stl")
        # The loaded vertices carry the link's scale already.
        write_binary_stl(os.path.join(out_dir, "arm", mesh_file), np.asarray(link.mesh.vertices, float) * factor,
                          np.asarray(link.mesh.triangles))
        entry["mesh"] = mesh_file
        entry["scale"] = 1.0 / factor
    with open(os.path.join(out_dir, "arm", "arm.json"), "w") as f:
        json.dump(arm_meta, f, indent=1)
    meta["arm"] = "arm/arm.json"
    for key in ("image_dir", "camera_poses", "initial_link_poses", "ground_truth", "ground_truth_joints"):
        if key in meta:
            meta[key] = os.path.join(seq_dir, meta[key])
    with open(os.path.join(out_dir, "sequence.json"), "w") as f:
        json.dump(meta, f, indent=1)
    return out_dir


def failing_link_frames(failures: list[dict], runs: int, at_least: int) -> list[str]:
    """Per link, the frames that failed in at least `at_least` of `runs` runs, as ranges:
    "link6: frames 52-57, 59 (7-8 of 8 runs)"; the links in the order of their first such frame."""
    by_link: dict[str, list[tuple[int, int]]] = {}
    for f in failures:
        if f["runs"] >= at_least:
            by_link.setdefault(f["link"], []).append((f["frame"], f["runs"]))
    lines = []
    for link, fr in sorted(by_link.items(), key=lambda kv: min(f for f, _ in kv[1])):
        frames = sorted(f for f, _ in fr)
        spans, start = [], frames[0]
        for a, b in zip(frames, frames[1:] + [None]):
            if b != a + 1:
                spans.append(f"{start}" if start == a else f"{start}-{a}")
                start = b
        lo, hi = min(n for _, n in fr), max(n for _, n in fr)
        count = f"{lo}" if lo == hi else f"{lo}-{hi}"
        lines.append(f"{link}: frame{'s' if len(frames) > 1 else ''} {', '.join(spans)} ({count} of {runs} runs)")
    return lines


def bench_spread(sequence: str, runs: int = 8, config: str | None = None, baseline: str | None = None,
                 progress=None) -> dict:
    """Tracks `runs` copies of a sequence (perturbation_factors) and returns the spread of the in-view success.

    config, baseline: configurations as for bench accuracy (baseline: tracked on the same copies too, for a
    paired difference). progress: called with each run's row. Returns rows (factor, success, t_median_mm,
    baseline_success), mean, std, min, max of success, failures (per in-view link-frame that failed in
    any run: link, frame, runs, most first; see failing_link_frames), and with a baseline paired
    (mean, std, better, worse).
    """
    from . import _add_row, _configs, _track_and_evaluate
    if runs < 1:
        raise ValueError(f"bench spread: runs must be at least 1, got {runs}")
    if not os.path.isfile(os.path.join(sequence, "sequence.json")):
        raise FileNotFoundError(f"{sequence}: no sequence.json")
    cfg, base_cfg = _configs(config, baseline)
    rows = []
    failed: dict[tuple[str, int], int] = {}
    tmp = tempfile.mkdtemp(prefix="linktrack-spread-")
    try:
        for k, factor in enumerate(perturbation_factors(runs)):
            path = sequence if factor == 1.0 else perturbed_copy(sequence, factor, os.path.join(tmp, f"copy{k}"))
            _, o, per_frame = _track_and_evaluate(path, cfg)
            for name, pf in per_frame.items():
                for f in np.flatnonzero(np.asarray(pf["in_view"], bool) & ~np.asarray(pf["success"], bool)):
                    failed[name, int(f)] = failed.get((name, int(f)), 0) + 1
            _add_row({"factor": factor, "success": o["success"], "t_median_mm": o["t_median_mm"]}, path, base_cfg,
                     rows, progress)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    s = np.array([r["success"] for r in rows], float)
    out = {"sequence": sequence, "config": config or "defaults", "rows": rows, "mean": float(s.mean()),
           "std": float(s.std(ddof=1)) if s.size > 1 else None, "min": float(s.min()), "max": float(s.max()),
           "failures": [{"link": k[0], "frame": k[1], "runs": v}
                        for k, v in sorted(failed.items(), key=lambda kv: (-kv[1], kv[0]))]}
    if base_cfg is not None:
        d = np.array([r["success"] - r["baseline_success"] for r in rows], float)
        out["baseline"] = baseline
        out["paired"] = {"mean": float(d.mean()), "std": float(d.std(ddof=1)) if d.size > 1 else None,
                         "better": int((d > 0).sum()), "worse": int((d < 0).sum())}
    return out
