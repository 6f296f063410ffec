"""Evaluation (linktrack.evaluate): known errors give the right figures, missing poses count,
visibility splits, JSON/plots/CLI, and the TUM output reads like evo reads it."""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import linktrack
from linktrack import evaluation as E
from linktrack import kinematics as kin
from linktrack import synth

FRAMES = 12


def write_plain_sequence(out: str, frames: int = FRAMES, seed: int = 1, width: int = 160, height: int = 120,
                         turn_away: bool = False) -> str:
    """A sequence with ground truth and grey images (no renderer needed): 4-link snake arm in motion,
    camera on the rig ring."""
    os.makedirs(os.path.join(out, "rgb"), exist_ok=True)
    linktrack.make_snake_arm(os.path.join(out, "arm"), n_links=4, name="snake4")
    arm = linktrack.Arm.from_json(os.path.join(out, "arm", "arm.json"))
    T = kin.forward_kinematics(arm, kin.smooth_trajectory(arm, frames, 30.0, seed=seed))
    cam = synth.camera_model(width, height)
    # Ring camera, pitched so that the arm (0.05 .. 0.4 m down) fills the view.
    T_wc = synth.rig_pose(np.linspace(0.0, 0.3, frames), np.full(frames, np.radians(35)), 0.3, -0.12)
    if turn_away:
        T_wc = T_wc @ np.diag([-1.0, 1.0, -1.0, 1.0])
    idx = list(range(frames))
    linktrack.write_tum(os.path.join(out, "camera_poses.txt"), idx, T_wc, 30.0)
    os.makedirs(os.path.join(out, "gt"), exist_ok=True)
    for i, name in enumerate(arm.link_names):
        linktrack.write_tum(os.path.join(out, "gt", f"{name}.txt"), idx, T[:, i], 30.0)
    with open(os.path.join(out, "initial_link_poses.json"), "w") as fh:
        json.dump({n: T[0, i].tolist() for i, n in enumerate(arm.link_names)}, fh)
    for f in idx:
        Image.new("RGB", (width, height), (128, 128, 128)).save(os.path.join(out, "rgb", f"{f:06d}.png"))
    with open(os.path.join(out, "sequence.json"), "w") as fh:
        json.dump({"format": "linkseq/1", "arm": "arm/arm.json",
                   "camera": {"width": width, "height": height, "K": cam.K.tolist(), "dist": [0.0] * 5},
                   "fps": 30.0, "frames": frames, "image_dir": "rgb", "camera_poses": "camera_poses.txt",
                   "initial_link_poses": "initial_link_poses.json", "ground_truth": "gt"}, fh)
    return out


@pytest.fixture(scope="module")
def seq(tmp_path_factory):
    return linktrack.Sequence.open(write_plain_sequence(str(tmp_path_factory.mktemp("seq"))))


def shifted(seq, fn) -> dict:
    """Ground truth with fn(T) applied to every pose: link -> (frames, 4, 4)."""
    return {n: np.stack([fn(T) for T in v]) for n, v in seq.ground_truth.items()}


def test_ground_truth_gives_zero_error(seq, tmp_path):
    pred = E.write_prediction(str(tmp_path / "pred"), seq, seq.ground_truth)
    r = linktrack.evaluate(seq, pred)
    for group in (r["overall"], r["overall"]["all"]):
        assert group["success"] == 1.0 and group["missing"] == 0
        for k in ("t_median_mm", "rot_median_deg", "axis_median_deg", "add_median_mm", "tip_median_mm",
                  "t_mean_mm", "add_mean_mm"):
            assert group[k] < 1e-4, k  # TUM keeps 9 decimals
    assert r["tip_link"] == "link3" and r["frames"] == FRAMES
    assert r["overall"]["n"] + r["overall"]["out_of_view"]["n"] == 4 * FRAMES
    # The folder path works as well as the Sequence.
    assert E.evaluate(seq.dir, pred)["overall"]["all"]["success"] == 1.0


def test_known_shift(seq):
    def shift(T):
        S = T.copy()
        S[0, 3] += 0.005
        return S
    r = E.evaluate_poses(seq, shifted(seq, shift))
    for name, s in r["links"].items():
        a = s["all"]
        assert a["t_median_mm"] == pytest.approx(5.0, abs=1e-9)
        assert a["add_median_mm"] == pytest.approx(5.0, abs=1e-6)
        assert a["tip_median_mm"] == pytest.approx(5.0, abs=1e-9)
        assert a["rot_median_deg"] == pytest.approx(0.0, abs=1e-6)
        assert a["axis_median_deg"] == pytest.approx(0.0, abs=1e-6)
        # 5 mm is above 10 % of the diameter for no link of this arm (diameter ~ 100 mm): success.
        assert s["success_threshold_mm"] > 5.0 and a["success"] == 1.0
    assert r["overall"]["all"]["t_mean_mm"] == pytest.approx(5.0)


@pytest.mark.parametrize("about, axis_err", [("x", 10.0), ("y", 10.0), ("z", 0.0)])
def test_known_rotation_about_the_link_origin(seq, about, axis_err):
    ang = np.radians(10.0)
    c, s_ = np.cos(ang), np.sin(ang)
    R = {"x": [[1, 0, 0], [0, c, -s_], [0, s_, c]], "y": [[c, 0, s_], [0, 1, 0], [-s_, 0, c]],
         "z": [[c, -s_, 0], [s_, c, 0], [0, 0, 1]]}[about]
    D = np.eye(4)
    D[:3, :3] = R
    r = E.evaluate_poses(seq, shifted(seq, lambda T: T @ D))  # about the link's own axes, at its origin
    for link in seq.arm.links:
        a = r["links"][link.name]["all"]
        assert a["rot_median_deg"] == pytest.approx(10.0, abs=1e-6)
        assert a["axis_median_deg"] == pytest.approx(axis_err, abs=1e-6)
        assert a["t_median_mm"] == pytest.approx(0.0, abs=1e-9)
        v = link.mesh.vertices.astype(np.float64)
        add = 1000 * np.linalg.norm(v @ np.asarray(R).T - v, axis=1).mean()
        assert a["add_median_mm"] == pytest.approx(add, rel=1e-6)
        tip = 1000 * np.linalg.norm(np.asarray(R) @ link.distal - link.distal)
        assert a["tip_median_mm"] == pytest.approx(tip, abs=1e-6)


def test_missing_link_file_and_frames(seq, tmp_path):
    pred = E.write_prediction(str(tmp_path / "pred"), seq, seq.ground_truth)
    os.remove(os.path.join(pred, "link2.txt"))
    # Drop frames 3 and 4 of link1.
    path = os.path.join(pred, "link1.txt")
    lines = open(path).read().splitlines()
    data = [ln for ln in lines if not ln.startswith("#")]
    keep = [ln for ln in lines if ln.startswith("#")] + [ln for i, ln in enumerate(data) if i not in (3, 4)]
    open(path, "w").write("\n".join(keep) + "\n")
    r = linktrack.evaluate(seq, pred)
    l2 = r["links"]["link2"]["all"]
    assert l2["missing"] == FRAMES and l2["success"] == 0.0 and l2["t_median_mm"] is None
    l1 = r["links"]["link1"]["all"]
    assert l1["missing"] == 2 and l1["success"] == pytest.approx((FRAMES - 2) / FRAMES)
    assert l1["t_median_mm"] < 1e-4  # the frames it has are right
    o = r["overall"]["all"]
    assert o["missing"] == FRAMES + 2
    assert o["success"] == pytest.approx((4 * FRAMES - FRAMES - 2) / (4 * FRAMES))
    # Only the predicted frames: the frames nobody wrote are left out (here none).
    assert E.evaluate(seq, pred, predicted_frames_only=True)["frames"] == FRAMES


def test_no_link_files_is_an_error(seq, tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no trajectory for any link"):
        linktrack.evaluate(seq, str(tmp_path / "empty"))
    with pytest.raises(FileNotFoundError, match="not found"):
        linktrack.evaluate(seq, str(tmp_path / "absent"))


def test_visibility_split(seq, tmp_path):
    vis = E.visible_fraction(seq)
    assert set(vis) == set(seq.arm.link_names)
    assert all(v.shape == (FRAMES,) and np.all((v >= 0) & (v <= 1)) for v in vis.values())
    assert vis["link0"].min() > 0.5  # the camera looks at the arm
    # The split adds up, and out-of-view figures are reported beside the in-view ones.
    r = E.evaluate_baseline(seq, "constant")
    for name, s in r["links"].items():
        assert s["n"] + s["out_of_view"]["n"] == s["all"]["n"] == FRAMES
        assert s["in_view_frames"] == int(np.sum(vis[name] >= 0.5))
    # A camera turned away (half a turn about its y axis) sees nothing.
    away = write_plain_sequence(str(tmp_path / "away"), turn_away=True)
    v2 = E.visible_fraction(away)
    assert all(np.all(v == 0) for v in v2.values())
    r2 = E.evaluate_baseline(away, "constant")
    assert r2["overall"]["n"] == 0 and r2["overall"]["success"] is None
    assert r2["overall"]["out_of_view"]["n"] == 4 * FRAMES


def test_baselines(seq):
    r = E.evaluate_baseline(seq, "constant")
    pf = r["per_frame"]["link3"]
    assert pf["add_mm"][0] < 1e-4 and pf["add_mm"][1:].max() > 0  # right at the start, then drifts
    h = E.evaluate_baseline(seq, "hold_last_seen")
    assert set(h["by_state"]) <= {"tracked", "filled"}
    assert h["by_state"]["tracked"]["add_median_mm"] < 1e-4
    with pytest.raises(ValueError, match="unknown baseline"):
        E.evaluate_baseline(seq, "oracle")


def test_status_states_are_counted(seq, tmp_path):
    states = {n: np.array(["tracked"] * FRAMES, dtype=object) for n in seq.arm.link_names}
    states["link3"][5:] = "filled"
    states["link2"][7] = "lost"
    pred = E.write_prediction(str(tmp_path / "pred"), seq, seq.ground_truth, states)
    r = linktrack.evaluate(seq, pred)
    assert r["links"]["link3"]["states"] == {"tracked": 5, "filled": FRAMES - 5, "lost": 0}
    assert r["by_state"]["lost"]["n"] == 1 and r["by_state"]["filled"]["n"] == FRAMES - 5


def test_json_plots_and_table(seq, tmp_path):
    r = E.evaluate_baseline(seq, "hold_last_seen")
    E.write_json(r, str(tmp_path / "r.json"))
    j = json.loads((tmp_path / "r.json").read_text())
    must = {"success", "t_median_mm", "rot_median_deg", "add_median_mm", "tip_median_mm", "missing"}
    for group in (j["overall"], j["overall"]["all"], j["overall"]["out_of_view"]):
        assert must <= set(group)
    for s in j["links"].values():
        assert must <= set(s) and must <= set(s["all"]) and must <= set(s["out_of_view"])
    assert "per_frame" not in j
    table = E.format_table(r)
    assert "link3" in table and "overall in view" in table and "overall all" in table
    from linktrack.plots import write_report
    report = write_report(r, str(tmp_path / "plots"))
    text = open(report).read()
    assert "| link3 |" in text
    for png in ("add.png", "rotation.png", "axis.png", "tip.png"):
        assert f"({png})" in text
        assert Image.open(tmp_path / "plots" / png).size[0] > 300


def test_tum_output_reads_like_evo(seq, tmp_path):
    """evo's read_tum_trajectory_file: csv rows split on single spaces, '#' lines skipped, 8 floats each."""
    pred = E.write_prediction(str(tmp_path / "pred"), seq, seq.ground_truth)
    for path in [os.path.join(pred, "link3.txt"), os.path.join(seq.dir, "gt", "link3.txt")]:
        with open(path) as fh:
            rows = list(csv.reader((ln for ln in fh if not ln.startswith("#")), delimiter=" "))
        assert len(rows) == FRAMES and all(len(r) == 8 for r in rows), rows[:2]
        mat = np.array(rows).astype(float)
        np.testing.assert_allclose(np.diff(mat[:, 0]), 1 / 30.0, atol=2e-6)
        np.testing.assert_allclose(np.linalg.norm(mat[:, 4:], axis=1), 1.0, atol=1e-8)


def run_cli(*args):
    env = dict(os.environ)
    return subprocess.run([sys.executable, "-m", "linktrack.cli", *args], capture_output=True, text=True, env=env)


def test_cli_eval(seq, tmp_path):
    pred = E.write_prediction(str(tmp_path / "pred"), seq, seq.ground_truth)
    p = run_cli("eval", seq.dir, pred, "--json", str(tmp_path / "r.json"), "--plots", str(tmp_path / "plots"))
    assert p.returncode == 0, p.stderr
    assert "overall in view" in p.stdout and (tmp_path / "r.json").exists()
    assert (tmp_path / "plots" / "report.md").exists()
    b = run_cli("eval", seq.dir, "--baseline", "constant", "--save-baseline", str(tmp_path / "base"))
    assert b.returncode == 0, b.stderr
    assert (tmp_path / "base" / "link0.txt").exists()


@pytest.mark.parametrize("which", ["sequence", "prediction"])
def test_cli_eval_bad_input(seq, tmp_path, which):
    args = (str(tmp_path / "nope"), str(tmp_path)) if which == "sequence" else (seq.dir, str(tmp_path / "nope"))
    p = run_cli("eval", *args)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "not found" in p.stderr, p.stderr


# --------------------------------------------------------------------------
# Joint errors (a URDF arm with ground_truth_joints)

def write_urdf_sequence(out: str, frames: int = FRAMES) -> str:
    """The plain sequence with its arm as a URDF snake whose j3_y joint slides (prismatic, metres)
    instead of turning, and gt_joints.csv; grey images."""
    from linktrack import armgen
    write_plain_sequence(out, frames)
    urdf = os.path.join(out, "arm", "robot.urdf")
    armgen.write_snake_urdf(os.path.join(out, "arm", "arm.json"), urdf, joint_limit_rad=0.3, mount_limit_rad=0.1)
    text = open(urdf).read()
    old = '<joint name="j3_y" type="revolute">'
    assert old in text
    open(urdf, "w").write(text.replace(old, '<joint name="j3_y" type="prismatic">'))
    arm = linktrack.Arm.from_urdf(urdf)
    k = arm.kinematics
    q = kin.joint_trajectory(k.lower, k.upper, frames, 30.0, seed=2, rms=0.1)
    T = np.stack([k.forward(qf) for qf in q])
    for i, name in enumerate(arm.link_names):
        linktrack.write_tum(os.path.join(out, "gt", f"{name}.txt"), list(range(frames)), T[:, i], 30.0)
    with open(os.path.join(out, "initial_link_poses.json"), "w") as fh:
        json.dump({n: T[0, i].tolist() for i, n in enumerate(arm.link_names)}, fh)
    with open(os.path.join(out, "gt_joints.csv"), "w") as fh:
        fh.write("frame," + ",".join(k.dof_names) + "\n")
        for f in range(frames):
            fh.write(f"{f}," + ",".join(repr(float(v)) for v in q[f]) + "\n")
    meta = json.load(open(os.path.join(out, "sequence.json")))
    meta.update(arm="arm/robot.urdf", ground_truth_joints="gt_joints.csv")
    json.dump(meta, open(os.path.join(out, "sequence.json"), "w"))
    return out


def test_joint_errors_of_a_known_perturbation(tmp_path):
    seq = linktrack.Sequence.open(write_urdf_sequence(str(tmp_path / "seq")))
    names, frames, q = E.read_joints_csv(seq.ground_truth_joints)
    assert dict(zip(names, seq.arm.kinematics.dof_types))["j3_y"] == "prismatic"
    est = q.copy()
    est[:, names.index("j1_x")] += np.radians(2.0)
    est[:, names.index("j2_x")] += 2 * np.pi + np.radians(1.0)  # a full turn more: 1 deg off
    est[:, names.index("j3_y")] -= 0.003                          # 3 mm
    pred = E.write_prediction(str(tmp_path / "pred"), seq, seq.ground_truth)
    with open(os.path.join(pred, "joints.csv"), "w") as fh:
        fh.write("frame," + ",".join(names) + "\n")
        for f in range(FRAMES):
            if f != 3:  # frame 3 has no row: missing
                fh.write(f"{f}," + ",".join(repr(float(v)) for v in est[f]) + "\n")
    r = E.evaluate(seq, pred)
    j = r["joints"]["joints"]
    assert j["j1_x"]["median"] == pytest.approx(2.0, abs=1e-6) and j["j1_x"]["p90"] == pytest.approx(2.0, abs=1e-6)
    assert j["j2_x"]["median"] == pytest.approx(1.0, abs=1e-6) and j["j2_x"]["unit"] == "deg"
    assert j["j3_y"]["unit"] == "mm" and j["j3_y"]["median"] == pytest.approx(3.0, abs=1e-6)
    assert j["mount_y"]["median"] == pytest.approx(0.0, abs=1e-6)
    assert all(v["missing"] == 1 and v["n"] == FRAMES for v in j.values())
    assert r["joints"]["missing"] == len(names)
    # Pooled over the 7 angular joints and 11 frames: 55 zeros, 11 of 1 deg, 11 of 2 deg.
    assert r["joints"]["median_deg"] == pytest.approx(0.0, abs=1e-6)
    assert r["joints"]["p90_deg"] == pytest.approx(2.0, abs=1e-6)
    assert r["joints"]["median_mm"] == pytest.approx(3.0, abs=1e-6)
    np.testing.assert_allclose(r["joints"]["per_frame"]["j3_y"][[0, 5]], [-3.0, -3.0], atol=1e-6)
    assert np.isnan(r["joints"]["per_frame"]["j1_x"][3])
    table = E.format_table(r)
    assert "median joint error 0.00 deg (p90 2.00)" in table and "prismatic 3.00 mm" in table
    E.write_json(r, str(tmp_path / "r.json"))
    js = json.loads((tmp_path / "r.json").read_text())["joints"]
    assert "per_frame" not in js and js["joints"]["j1_x"]["median"] == pytest.approx(2.0, abs=1e-6)
    from linktrack.plots import write_report
    text = open(write_report(r, str(tmp_path / "plots"))).read()
    assert "(joints.png)" in text and "| j3_y | prismatic |" in text
    assert Image.open(tmp_path / "plots" / "joints.png").size[0] > 300
    # No joints.csv: no joint section; a joints file that names no true joint: none either.
    os.remove(os.path.join(pred, "joints.csv"))
    assert E.evaluate(seq, pred)["joints"] is None
    assert E.joint_errors(seq, {"elbow": np.zeros(FRAMES)}, np.arange(FRAMES)) is None


def test_cli_eval_prints_the_joint_errors(tmp_path):
    seq = linktrack.Sequence.open(write_urdf_sequence(str(tmp_path / "seq")))
    pred = E.write_prediction(str(tmp_path / "pred"), seq, seq.ground_truth)
    names, frames, q = E.read_joints_csv(seq.ground_truth_joints)
    with open(os.path.join(pred, "joints.csv"), "w") as fh:
        fh.write("frame," + ",".join(names[:3]) + "\n")  # only three joints estimated
        for f in range(FRAMES):
            fh.write(f"{f}," + ",".join(repr(float(v) + 0.01) for v in q[f, :3]) + "\n")
    p = run_cli("eval", seq.dir, pred, "--json", str(tmp_path / "r.json"))
    assert p.returncode == 0, p.stderr
    assert "median joint error 0.57 deg" in p.stdout and "no estimate for j1_y" in p.stdout, p.stdout
    assert json.loads((tmp_path / "r.json").read_text())["joints"]["median_deg"] == pytest.approx(0.573, abs=1e-3)
    (tmp_path / "bad.csv").write_text("time,a\n0,1\n")
    with pytest.raises(ValueError, match="bad.csv: line 1"):
        E.read_joints_csv(str(tmp_path / "bad.csv"))


def test_joints_from_link_poses_recover_the_true_joints(tmp_path):
    seq = linktrack.Sequence.open(write_urdf_sequence(str(tmp_path / "seq")))
    names, frames, q = E.read_joints_csv(seq.ground_truth_joints)
    poses = {n: v.copy() for n, v in seq.ground_truth.items()}
    poses["link2"][4] = np.nan
    est = E.joints_from_link_poses(seq.arm, poses)
    assert list(est) == names
    for d, n in enumerate(names):
        ok = np.arange(FRAMES) != 4
        np.testing.assert_allclose(est[n][ok], q[ok, d], atol=1e-5, err_msg=n)
        assert np.isnan(est[n][4])
    j = E.joint_errors(seq, est, np.arange(FRAMES))
    assert j["median_deg"] < 1e-3 and j["missing"] == len(names)
    with pytest.raises(ValueError, match="no joints"):
        E.joints_from_link_poses(linktrack.Arm.from_json(os.path.join(seq.dir, "arm", "arm.json")), poses)
