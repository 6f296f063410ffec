"""Accuracy of a tracking output against a sequence's ground truth.

A tracking output is a folder of ``<link>.txt`` TUM files (``T_world_link``)
and optionally ``status.csv`` (see the sequence-format spec). Per link and
frame this module measures:

- ``t``: distance between the estimated and true link origins (mm);
- ``rot``: angle of the rotation between the two poses (deg);
- ``axis``: angle between the estimated and true proximal->distal axes
  (deg; blind to the roll about the axis);
- ``add``: mean distance over the mesh's welded vertices after applying both
  poses (mm), and success = ADD < 10 % of the link's mesh diameter;
- ``tip``: error of the link's distal point (mm); over the arm, the distal
  point of the *tip link* (the leaf farthest from the base along the chain).

A frame or link without a pose is *missing*: it counts as a failure and is
counted, and it is left out of the medians and means.

Figures are split by visibility: a link-frame is *in view* when at least half
of its mesh vertices, at the ground-truth pose, project inside the image with
z > 0. ``overall`` holds the in-view figures of all links pooled, with
``all`` and ``out_of_view`` beside them; ``links`` the same per link.

Joint errors: when the sequence names ``ground_truth_joints`` (a URDF arm)
and the tracking output holds ``joints.csv``, ``joints`` gives per joint the
median and 90th percentile of the absolute error -- degrees for revolute and
continuous joints (angles wrapped to +-180 deg), millimetres for prismatic
ones -- and over all joints and frames the median angular error (and the
median prismatic one). A frame without a row is missing; it is counted and
left out of the figures.

Baselines for comparison: :func:`evaluate_baseline` with ``constant`` (keep
the initial pose) or ``hold_last_seen`` (an oracle that knows the true pose
while the link is in view and holds the last one seen while it is not, so
what topology filling must beat).
"""
from __future__ import annotations

import json
import math
import os
from typing import Mapping

import numpy as np

from . import _core
from .kinematics import Chain

STATES = ("tracked", "filled", "lost")
SUCCESS_FRACTION = 0.10  # success: ADD below this fraction of the link's diameter
IN_VIEW_FRACTION = 0.5   # in view: at least this fraction of the vertices inside the image
ERROR_KEYS = ("t_mm", "rot_deg", "axis_deg", "add_mm", "tip_mm")  # per-frame errors of a link
SUMMARY_KEYS = ("n", "missing", "success", "t_median_mm", "t_mean_mm", "rot_median_deg", "rot_mean_deg",
                "axis_median_deg", "axis_mean_deg", "add_median_mm", "add_mean_mm", "tip_median_mm", "tip_mean_mm")


# --------------------------------------------------------------------------
# Inputs

def open_sequence(seq) -> "_core.Sequence":
    """A ``linktrack.Sequence`` from itself or from a folder / sequence.json path."""
    if isinstance(seq, _core.Sequence):
        return seq
    return _core.Sequence.open(os.fspath(seq))


def read_prediction(pred_dir: str, seq) -> tuple[dict, dict]:
    """Reads a tracking output folder for a sequence.

    Returns ``poses``: link name -> (frames, 4, 4) float64 T_world_link with
    NaN where a frame has no pose (every link of the arm is present, a link
    without a file is all NaN), and ``states``: link name -> (frames,) object
    array of 'tracked'/'filled'/'lost' or None (no status row).
    FileNotFoundError when the folder is missing; ValueError when it holds no
    file for any link of the arm.
    """
    seq = open_sequence(seq)
    pred_dir = os.fspath(pred_dir)
    if not os.path.isdir(pred_dir):
        raise FileNotFoundError(f"{pred_dir}: tracking output folder not found")
    names = seq.arm.link_names
    raw = _core.read_tracking_output(pred_dir, seq.fps, list(names))
    if not any(n in raw["poses"] for n in names):
        raise ValueError(f"{pred_dir}: no trajectory for any link of the arm "
                         f"(expected {names[0]}.txt ... {names[-1]}.txt)")
    F = seq.frames
    poses = {}
    for n in names:
        arr = np.full((F, 4, 4), np.nan)
        for f, T in raw["poses"].get(n, {}).items():
            if 0 <= f < F:
                arr[f] = T
        poses[n] = arr
    states = {n: np.full(F, None, dtype=object) for n in names}
    for frame, link, state, _score, _inliers in raw["status"]:
        if link in states and 0 <= frame < F:
            states[link][frame] = state
    return poses, states


def write_prediction(out_dir: str, seq, poses: Mapping[str, np.ndarray], states: Mapping[str, np.ndarray] | None = None,
                     comment: str = "") -> str:
    """Writes a tracking output folder (TUM per link, status.csv when states are given).

    poses: link name -> (frames, 4, 4) T_world_link; rows with NaN are left
    out (missing). states: link name -> (frames,) of 'tracked'/'filled'/'lost'
    or None. Returns out_dir.
    """
    seq = open_sequence(seq)
    os.makedirs(out_dir, exist_ok=True)
    for name, arr in poses.items():
        arr = np.asarray(arr, float)
        ok = np.flatnonzero(np.all(np.isfinite(arr.reshape(len(arr), -1)), 1))
        _core.write_tum(os.path.join(out_dir, f"{name}.txt"), [int(i) for i in ok], arr[ok], seq.fps,
                        comment or f"T_world_{name}")
    if states is not None:
        with open(os.path.join(out_dir, "status.csv"), "w") as fh:
            fh.write("frame,link,state,score,inliers\n")
            for f in range(seq.frames):
                for name in seq.arm.link_names:
                    s = states.get(name)
                    if s is not None and s[f] is not None:
                        fh.write(f"{f},{name},{s[f]},0,0\n")
    return out_dir


def read_joints_csv(path: str) -> tuple[list, np.ndarray, np.ndarray]:
    """A joints CSV (``frame,<joint name>,...``): (names, frames (rows,) int, values (rows, joints) float64)."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: joints file not found")
    with open(path) as fh:
        header = fh.readline().strip().split(",")
        if len(header) < 2 or header[0].strip() != "frame":
            raise ValueError(f"{path}: line 1: expected the header frame,<joint name>,... got {','.join(header)!r}")
        names = [h.strip() for h in header[1:]]
        frames, rows = [], []
        for lineno, line in enumerate(fh, start=2):
            if not line.strip():
                continue
            parts = line.strip().split(",")
            if len(parts) != len(header):
                raise ValueError(f"{path}: line {lineno}: expected {len(header)} values, got {len(parts)}")
            try:
                frames.append(int(parts[0]))
                rows.append([float(x) for x in parts[1:]])
            except ValueError:
                raise ValueError(f"{path}: line {lineno}: not a frame number and numbers: {line.strip()!r}") from None
    return names, np.asarray(frames, int), np.asarray(rows, float).reshape(len(rows), len(names))


def _joints_by_frame(names, frames, values, F: int) -> dict:
    """joint name -> (F,) with NaN for frames without a row."""
    out = {}
    for k, n in enumerate(names):
        arr = np.full(F, np.nan)
        ok = (frames >= 0) & (frames < F)
        arr[frames[ok]] = values[ok, k]
        out[n] = arr
    return out


# --------------------------------------------------------------------------
# Visibility

def visible_fraction(seq) -> dict:
    """Fraction of each link's mesh vertices inside the image at its true pose.

    Returns link name -> (frames,) float64 in [0, 1]; a vertex counts when its
    camera-frame z > 0 and its projection (with distortion) falls inside the
    image, pixel centres at integers, so the border is at -0.5 and W - 0.5.
    """
    seq = open_sequence(seq)
    gt = _require_ground_truth(seq)
    cam = seq.camera
    W, H, K = cam.width, cam.height, cam.K
    T_cam_world = np.linalg.inv(seq.camera_poses)                    # (F, 4, 4)
    distorted = np.any(np.asarray(cam.dist) != 0)
    out = {}
    for link in seq.arm.links:
        v = link.mesh.vertices.astype(np.float64)                    # (V, 3)
        T = T_cam_world @ gt[link.name]                              # (F, 4, 4) T_cam_link
        p = np.einsum("fij,vj->fvi", T[:, :3, :3], v) + T[:, None, :3, 3]  # (F, V, 3)
        front = p[..., 2] > 1e-9
        z = np.where(front, p[..., 2], 1.0)
        # The ideal projection first: far-off points can fold back into the image under distortion.
        u = K[0, 0] * p[..., 0] / z + K[0, 2]
        w = K[1, 1] * p[..., 1] / z + K[1, 2]
        inside = front & (u >= -0.5) & (u <= W - 0.5) & (w >= -0.5) & (w <= H - 0.5)
        if distorted:
            near = front & (np.abs(u - K[0, 2]) < W) & (np.abs(w - K[1, 2]) < H)
            px = np.full(p.shape[:2] + (2,), np.nan)
            px[near] = cam.project(p[near])
            inside = (near & (px[..., 0] >= -0.5) & (px[..., 0] <= W - 0.5)
                      & (px[..., 1] >= -0.5) & (px[..., 1] <= H - 0.5))
        out[link.name] = inside.mean(1)
    return out


# --------------------------------------------------------------------------
# Errors

def _require_ground_truth(seq):
    gt = seq.ground_truth
    if gt is None:
        raise ValueError(f"{seq.dir}: the sequence has no ground truth (sequence.json: ground_truth)")
    return gt


def rotation_angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Angle of Ra^T Rb (deg): (..., 3, 3) x2 -> (...). Precise near 0 (chordal form)."""
    chord = np.linalg.norm(Ra - Rb, axis=(-2, -1)) / (2 * math.sqrt(2))
    return np.degrees(2 * np.arcsin(np.clip(chord, 0, 1)))


def vector_angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between vectors (deg): (..., 3) x2 -> (...)."""
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, -1)))


def link_errors(link, T_est: np.ndarray, T_gt: np.ndarray) -> dict:
    """Per-frame errors of one link: (F, 4, 4) x2 -> dict of (F,) float64 (NaN where T_est is NaN).

    Keys: t_mm, rot_deg, axis_deg, add_mm, tip_mm (the link's distal point).
    """
    Re, Rg = T_est[:, :3, :3], T_gt[:, :3, :3]
    te, tg = T_est[:, :3, 3], T_gt[:, :3, 3]
    prox, dist = np.asarray(link.proximal, float), np.asarray(link.distal, float)
    axis = (dist - prox) / np.linalg.norm(dist - prox)
    v = link.mesh.vertices.astype(np.float64)
    d = np.einsum("fij,vj->fvi", Re - Rg, v) + (te - tg)[:, None, :]
    return {
        "t_mm": 1000 * np.linalg.norm(te - tg, axis=1),
        "rot_deg": rotation_angle_deg(Re, Rg),
        "axis_deg": vector_angle_deg(Re @ axis, Rg @ axis),
        "add_mm": 1000 * np.linalg.norm(d, axis=2).mean(1),
        "tip_mm": 1000 * np.linalg.norm((Re - Rg) @ dist + te - tg, axis=1),
    }


def _stat(x: np.ndarray, fn) -> float | None:
    x = x[np.isfinite(x)]
    return float(fn(x)) if len(x) else None


def summarise(err: Mapping[str, np.ndarray], success: np.ndarray, missing: np.ndarray,
              tip_mm: np.ndarray | None = None) -> dict:
    """Figures of a group of link-frames (1-D arrays over the group).

    err: t_mm, rot_deg, axis_deg, add_mm (NaN where missing); success, missing:
    bool; tip_mm: the tip errors that count for this group (default
    err['tip_mm']). Medians and means leave missing link-frames out; success
    counts them as failures. Figures of an empty group are None.
    """
    n = int(len(missing))
    tip = err["tip_mm"] if tip_mm is None else tip_mm
    out = {"n": n, "missing": int(np.sum(missing)),
           "success": float(np.mean(success)) if n else None}
    for key, arr, unit in (("t", err["t_mm"], "mm"), ("rot", err["rot_deg"], "deg"), ("axis", err["axis_deg"], "deg"),
                           ("add", err["add_mm"], "mm"), ("tip", tip, "mm")):
        out[f"{key}_median_{unit}"] = _stat(arr, np.median)
        out[f"{key}_mean_{unit}"] = _stat(arr, np.mean)
    return out


def joint_types(seq, names) -> dict:
    """joint name -> 'revolute' / 'continuous' / 'prismatic': the arm's types where it knows the joint
    (a URDF arm), else 'revolute' (angles)."""
    k = seq.arm.kinematics
    known = dict(zip(k.dof_names, k.dof_types)) if k is not None else {}
    return {n: known.get(n, "revolute") for n in names}


def joint_errors(seq, est: Mapping[str, np.ndarray], frames: np.ndarray) -> dict | None:
    """Errors of estimated joint positions against the sequence's ground_truth_joints.

    est: joint name -> (seq.frames,) positions, NaN where a frame has none.
    frames: the frame indices to judge. Returns None when the sequence names
    no ground-truth joints or no estimated joint matches one by name; else a
    dict: ``joints`` (name -> type, unit, n, missing, median, p90 of |error|
    in that unit), ``median_deg`` / ``p90_deg`` over all angular joints and
    frames (``median_mm`` / ``p90_mm`` over prismatic ones, when there are),
    ``missing``, ``unmatched`` (true joints without an estimate) and
    ``per_frame`` (name -> (len(frames),) signed error in that unit).
    """
    if not seq.ground_truth_joints:
        return None
    names, gframes, gvals = read_joints_csv(seq.ground_truth_joints)
    gt = _joints_by_frame(names, gframes, gvals, seq.frames)
    matched = [n for n in names if n in est]
    if not matched:
        return None
    types = joint_types(seq, matched)
    per_joint, per_frame, pooled = {}, {}, {"deg": [], "mm": []}
    missing_total = 0
    for n in matched:
        e, g = np.asarray(est[n], float)[frames], gt[n][frames]
        if types[n] == "prismatic":
            err, unit = 1000 * (e - g), "mm"
        else:
            err, unit = np.degrees(np.angle(np.exp(1j * (e - g)))), "deg"   # wrapped to +-180
        missing = ~np.isfinite(e)
        missing_total += int(missing.sum())
        a = np.abs(err[np.isfinite(err)])
        per_joint[n] = {"type": types[n], "unit": unit, "n": int(len(err)), "missing": int(missing.sum()),
                        "median": float(np.median(a)) if len(a) else None,
                        "p90": float(np.percentile(a, 90)) if len(a) else None}
        per_frame[n] = err
        pooled[unit].append(a)
    out = {"joints": per_joint, "missing": missing_total, "unmatched": [n for n in names if n not in est],
           "per_frame": per_frame}
    for unit in ("deg", "mm"):
        if pooled[unit]:
            a = np.concatenate(pooled[unit])
            out[f"median_{unit}"] = float(np.median(a)) if len(a) else None
            out[f"p90_{unit}"] = float(np.percentile(a, 90)) if len(a) else None
    return out


def joints_from_link_poses(urdf_arm, poses: Mapping[str, np.ndarray], q0=None) -> dict:
    """The joint positions nearest each frame's link poses (inverse kinematics of a URDF arm, within its
    limits), so that a tracker without joints (the cone model) can be judged in joint space too.

    poses: link name -> (frames, 4, 4) T_world_link (NaN rows: missing); every link of urdf_arm
    must be there. Each frame starts from the previous frame's answer (q0 first, default zero
    clamped into the limits). Returns joint name -> (frames,), NaN where a frame's poses are missing.
    """
    k = urdf_arm.kinematics
    if k is None:
        raise ValueError("joints_from_link_poses: the arm has no joints (a cone-model arm)")
    T = np.stack([np.asarray(poses[n], float) for n in urdf_arm.link_names], 1)  # (F, n, 4, 4)
    q = np.clip(np.zeros(k.num_dofs) if q0 is None else np.asarray(q0, float), k.lower, k.upper)
    out = np.full((len(T), k.num_dofs), np.nan)
    for f, Tf in enumerate(T):
        if np.all(np.isfinite(Tf)):
            q = np.asarray(k.inverse(Tf, q)[0], float)
            out[f] = q
    return {n: out[:, d] for d, n in enumerate(k.dof_names)}


def _masks(in_view: np.ndarray) -> dict:
    return {"in_view": in_view, "out_of_view": ~in_view, "all": np.ones_like(in_view)}


def _by_visibility(in_view: np.ndarray, fn) -> dict:
    """The in-view figures fn(mask, group), with those of 'out_of_view' and 'all' beside them."""
    vals = {g: fn(m, g) for g, m in _masks(in_view).items()}
    out = dict(vals["in_view"])
    out["out_of_view"], out["all"] = vals["out_of_view"], vals["all"]
    return out


def evaluate_poses(seq, poses: Mapping[str, np.ndarray], states: Mapping[str, np.ndarray] | None = None,
                   frames: np.ndarray | None = None, prediction: str | None = None,
                   joints: Mapping[str, np.ndarray] | None = None) -> dict:
    """Accuracy of estimated poses against the sequence's ground truth.

    poses: link name -> (frames, 4, 4) T_world_link, NaN rows for missing
    frames (a link absent from the mapping is missing at every frame).
    states: link name -> (frames,) 'tracked'/'filled'/'lost'/None, optional.
    frames: the frame indices to evaluate (default: all of the sequence).
    joints: joint name -> (frames,) estimated positions, NaN where missing
    (judged by :func:`joint_errors` when the sequence has true joints).
    Returns the result dict (see :func:`evaluate`).
    """
    seq = open_sequence(seq)
    gt = _require_ground_truth(seq)
    F = seq.frames
    frames = np.arange(F) if frames is None else np.asarray(sorted(set(int(f) for f in frames)), int)
    if len(frames) == 0:
        raise ValueError("evaluate: no frames to evaluate")
    if frames.min() < 0 or frames.max() >= F:
        raise ValueError(f"evaluate: frames must lie in 0..{F - 1}")
    chain = Chain.from_arm(seq.arm)
    tip = seq.arm.links[chain.tip()].name
    vis = visible_fraction(seq)
    per_frame, links_out = {}, {}
    pooled = {k: [] for k in ERROR_KEYS + ("success", "missing", "in_view", "state")}
    for link in seq.arm.links:
        name = link.name
        T = np.asarray(poses.get(name, np.full((F, 4, 4), np.nan)), float)
        if T.shape != (F, 4, 4):
            raise ValueError(f"evaluate: poses[{name!r}]: expected shape ({F}, 4, 4), got {T.shape}")
        T = T[frames]
        missing = ~np.all(np.isfinite(T.reshape(len(T), -1)), 1)
        T_safe = np.where(missing[:, None, None], np.eye(4), T)
        err = link_errors(link, T_safe, gt[name][frames])
        for k in err:
            err[k][missing] = np.nan
        threshold_mm = 1000 * SUCCESS_FRACTION * link.mesh.diameter
        success = ~missing & (err["add_mm"] < threshold_mm)
        in_view = vis[name][frames] >= IN_VIEW_FRACTION
        st = (np.asarray(states[name], dtype=object)[frames] if states is not None and name in states
              else np.full(len(frames), None, dtype=object))
        entry = _by_visibility(in_view, lambda m, g: summarise({k: v[m] for k, v in err.items()},
                                                               success[m], missing[m]))
        entry["diameter_mm"] = 1000 * link.mesh.diameter
        entry["success_threshold_mm"] = threshold_mm
        entry["in_view_frames"] = int(in_view.sum())
        entry["states"] = {s: int(np.sum(st == s)) for s in STATES}
        links_out[name] = entry
        per_frame[name] = dict(err, success=success, missing=missing, in_view=in_view,
                               visible_fraction=vis[name][frames], state=st)
        for k in ERROR_KEYS:
            pooled[k].append(err[k])
        pooled["success"].append(success)
        pooled["missing"].append(missing)
        pooled["in_view"].append(in_view)
        pooled["state"].append(st)
    P = {k: np.concatenate(v) for k, v in pooled.items()}
    pt = per_frame[tip]
    tip_masks = _masks(pt["in_view"])  # the tip figures follow the tip link's own visibility
    overall = _by_visibility(P["in_view"], lambda m, g: summarise(
        {k: P[k][m] for k in ERROR_KEYS}, P["success"][m], P["missing"][m],
        tip_mm=pt["tip_mm"][tip_masks[g]]))
    by_state = {}
    for s in STATES:
        mask = P["state"] == s
        if mask.any():
            by_state[s] = summarise({k: P[k][mask] for k in ERROR_KEYS}, P["success"][mask], P["missing"][mask])
    joint_result = joint_errors(seq, joints, frames) if joints else None
    return {
        "sequence": seq.dir,
        "prediction": prediction,
        "joints": joint_result,
        "frames": int(len(frames)),
        "frame_indices": [int(frames[0]), int(frames[-1])],
        "tip_link": tip,
        "success_rule": f"ADD < {SUCCESS_FRACTION:.0%} of the link's mesh diameter",
        "in_view_rule": f"at least {IN_VIEW_FRACTION:.0%} of the mesh vertices in the image (true pose)",
        "overall": overall,
        "links": links_out,
        "by_state": by_state,
        "per_frame": per_frame,
        "frame_list": frames,
    }


def evaluate(seq, pred_dir: str, predicted_frames_only: bool = False) -> dict:
    """Accuracy of the tracking output in ``pred_dir`` against ``seq``'s ground truth.

    seq: a ``linktrack.Sequence`` or its folder. predicted_frames_only: judge
    only the frames that at least one link file has (default: every frame of
    the sequence, so a frame the tracker never wrote counts as missing).

    Returns a dict: ``overall`` (in-view figures pooled over the arm, keys
    :data:`SUMMARY_KEYS`, with ``all`` and ``out_of_view`` dicts beside
    them), ``links`` (the same per link, plus diameter, success threshold,
    state counts), ``by_state`` (figures per status.csv state), ``tip_link``,
    and ``per_frame`` (link name -> per-frame arrays; left out of
    :func:`to_json`), and ``joints`` (see :func:`joint_errors`; None
    without true joints or without ``joints.csv`` in pred_dir).
    """
    seq = open_sequence(seq)
    poses, states = read_prediction(pred_dir, seq)
    joints = None
    jpath = os.path.join(os.fspath(pred_dir), "joints.csv")
    if seq.ground_truth_joints and os.path.isfile(jpath):
        joints = _joints_by_frame(*read_joints_csv(jpath), seq.frames)
    frames = None
    if predicted_frames_only:
        have = np.zeros(seq.frames, bool)
        for arr in poses.values():
            have |= np.all(np.isfinite(arr.reshape(len(arr), -1)), 1)
        frames = np.flatnonzero(have)
    return evaluate_poses(seq, poses, states, frames=frames, prediction=os.fspath(pred_dir), joints=joints)


# --------------------------------------------------------------------------
# Baselines

def constant_prediction(seq) -> dict:
    """Every link keeps its initial pose: link name -> (frames, 4, 4)."""
    seq = open_sequence(seq)
    return {n: np.repeat(T[None], seq.frames, 0) for n, T in seq.initial_poses.items()}


def hold_last_seen(seq) -> tuple[dict, dict]:
    """The true pose while a link is in view, the last in-view one while it is not.

    Before a link is first seen it keeps its initial pose. Returns (poses,
    states): states are 'tracked' in view and 'filled' out of view.
    """
    seq = open_sequence(seq)
    gt = _require_ground_truth(seq)
    vis = visible_fraction(seq)
    poses, states = {}, {}
    for name, T0 in seq.initial_poses.items():
        seen = vis[name] >= IN_VIEW_FRACTION
        out = np.empty((seq.frames, 4, 4))
        last = T0
        for f in range(seq.frames):
            if seen[f]:
                last = gt[name][f]
            out[f] = last
        poses[name] = out
        states[name] = np.where(seen, "tracked", "filled").astype(object)
    return poses, states


BASELINES = ("constant", "hold_last_seen")


def baseline_prediction(seq, mode: str = "constant") -> tuple[dict, dict | None]:
    """(poses, states) of a baseline: 'constant' or 'hold_last_seen'."""
    if mode == "constant":
        return constant_prediction(seq), None
    if mode == "hold_last_seen":
        return hold_last_seen(seq)
    raise ValueError(f"unknown baseline '{mode}' (expected one of {', '.join(BASELINES)})")


def evaluate_baseline(seq, mode: str = "constant") -> dict:
    """Accuracy of a baseline prediction (see :func:`baseline_prediction`)."""
    seq = open_sequence(seq)
    poses, states = baseline_prediction(seq, mode)
    return evaluate_poses(seq, poses, states, prediction=f"baseline:{mode}")


# --------------------------------------------------------------------------
# Output

def to_json(result: dict) -> dict:
    """The result without its per-frame arrays, ready for json.dump."""
    out = {k: v for k, v in result.items() if k not in ("per_frame", "frame_list")}
    if out.get("joints"):
        out["joints"] = {k: v for k, v in out["joints"].items() if k != "per_frame"}
    return out


def write_json(result: dict, path: str) -> None:
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    with open(path, "w") as fh:
        json.dump(to_json(result), fh, indent=1)
        fh.write("\n")


def _fmt(x, spec: str = ".1f") -> str:
    return "-" if x is None else format(x, spec)


def _pct(x, spec: str = ".0f") -> str:
    return "-" if x is None else format(100 * x, spec) + "%"


def format_table(result: dict) -> str:
    """A plain-text table: one row per link (in-view figures), then the overall lines."""
    head = (f"{'link':<10}{'in view':>8}{'success':>9}{'t mm':>8}{'rot deg':>9}{'axis deg':>9}"
            f"{'ADD mm':>8}{'tip mm':>8}{'missing':>8}   {'all: success':>12}{'ADD mm':>8}")
    rule = "-" * len(head)

    def row(label, s, in_view_n):
        return (f"{label:<10}{in_view_n:>8}{_pct(s['success']):>9}{_fmt(s['t_median_mm']):>8}"
                f"{_fmt(s['rot_median_deg']):>9}{_fmt(s['axis_median_deg']):>9}{_fmt(s['add_median_mm']):>8}"
                f"{_fmt(s['tip_median_mm']):>8}{s['missing']:>8}   {_pct(s['all']['success']):>12}"
                f"{_fmt(s['all']['add_median_mm']):>8}")

    lines = [head, rule] + [row(name, s, s["in_view_frames"]) for name, s in result["links"].items()]
    o = result["overall"]
    lines += [rule, row("arm", o, o["n"]), ""]
    for g, label in ((o, "in view"), (o["out_of_view"], "out of view"), (o["all"], "all")):
        lines.append(
            f"overall {label:<12} link-frames {g['n']:>5}  success {_pct(g['success'], '.1f')}"
            f"  t {_fmt(g['t_median_mm'])} mm  rot {_fmt(g['rot_median_deg'])} deg"
            f"  axis {_fmt(g['axis_median_deg'])} deg  ADD {_fmt(g['add_median_mm'])} mm"
            f"  tip ({result['tip_link']}) {_fmt(g['tip_median_mm'])} mm  missing {g['missing']}   (medians)")
    if result.get("by_state"):
        parts = [f"{s}: {v['n']} ({_pct(v['success'])} success, ADD {_fmt(v['add_median_mm'])} mm)"
                 for s, v in result["by_state"].items()]
        lines.append("by state: " + "; ".join(parts))
    if result.get("joints"):
        lines += [""] + format_joint_table(result["joints"]).splitlines()
    return "\n".join(lines)


def format_joint_table(j: dict) -> str:
    """The joint errors: one row per joint (median and p90 of |error|), then the overall line."""
    head = f"{'joint':<16}{'type':>11}{'median':>9}{'p90':>9}{'unit':>6}{'missing':>9}"
    lines = [head, "-" * len(head)]
    for name, r in j["joints"].items():
        lines.append(f"{name:<16}{r['type']:>11}{_fmt(r['median'], '.2f'):>9}{_fmt(r['p90'], '.2f'):>9}"
                     f"{r['unit']:>6}{r['missing']:>9}")
    parts = [f"median joint error {_fmt(j.get('median_deg'), '.2f')} deg (p90 {_fmt(j.get('p90_deg'), '.2f')})"]
    if "median_mm" in j:
        parts.append(f"prismatic {_fmt(j['median_mm'], '.2f')} mm (p90 {_fmt(j['p90_mm'], '.2f')})")
    if j["unmatched"]:
        parts.append(f"no estimate for {', '.join(j['unmatched'])}")
    lines += ["-" * len(head), "; ".join(parts) + f"; missing {j['missing']}"]
    return "\n".join(lines)


# --------------------------------------------------------------------------
# Command line: linktrack eval
