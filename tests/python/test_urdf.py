"""URDF arms from Python: the parser through the bindings, forward and inverse
kinematics, and the tracker in joint space on the shared snake's URDF."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import linktrack as lt

from conftest import SHARED

SNAKE = os.path.join(SHARED, "data", "sample-snake8")
IIWA = os.path.join(SHARED, "data", "sample-iiwa")


def _need(path):
    if not os.path.isfile(os.path.join(path, "sequence.json")):
        pytest.skip("../shared is absent")
    return path


def _read_joints(path):
    with open(path) as f:
        names = f.readline().strip().split(",")[1:]
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return names, data[:, 0].astype(int), data[:, 1:]


@pytest.fixture
def snake_urdf_seq(tmp_path):
    """The shared snake sample, read through its URDF (links in place, sequence.json naming arm/robot.urdf)."""
    src = _need(SNAKE)
    dst = tmp_path / "snake-urdf"
    dst.mkdir()
    for name in os.listdir(src):
        if name != "sequence.json":
            os.symlink(os.path.join(src, name), dst / name)
    seq = json.load(open(os.path.join(src, "sequence.json")))
    seq["arm"] = "arm/robot.urdf"
    seq["ground_truth_joints"] = "gt_joints.csv"
    (dst / "sequence.json").write_text(json.dumps(seq))
    return str(dst)


def test_iiwa_urdf_loads_with_its_revolute_joints():
    arm = lt.Arm.load(os.path.join(_need(IIWA), "arm", "robot.urdf"))
    k = arm.kinematics
    assert arm.link_names == [f"link{i}" for i in range(8)]
    assert k.dof_names == [f"joint{i}" for i in range(1, 8)]
    assert k.dof_types == ["revolute"] * 7
    assert k.root_is_world
    np.testing.assert_allclose(k.upper, -k.lower)
    assert lt.Arm.load(os.path.join(IIWA, "arm", "arm.json")).kinematics is None


def test_iiwa_true_joints_give_the_true_link_poses():
    seq = lt.Sequence.open(_need(IIWA))
    k = seq.arm.kinematics
    names, frames, q = _read_joints(seq.ground_truth_joints)
    assert names == k.dof_names
    gt = seq.ground_truth
    for i in range(0, len(frames), 7):
        T = k.forward(q[i])
        for l, name in enumerate(seq.arm.link_names):
            np.testing.assert_allclose(T[l], gt[name][frames[i]], atol=1e-6)
    q_back, _ = k.inverse(np.stack([gt[n][frames[0]] for n in seq.arm.link_names]), np.zeros(7))
    np.testing.assert_allclose(q_back, q[0], atol=1e-6)


def test_inverse_keeps_within_the_limits():
    arm = lt.Arm.load(os.path.join(_need(IIWA), "arm", "robot.urdf"))
    k = arm.kinematics
    q = k.upper.copy()
    q[3] += 0.5  # past joint4's limit
    T = np.array([np.eye(4)] * 8)
    T[:] = k.forward(k.clamp(q))
    got, _ = k.inverse(T, np.zeros(7))
    assert np.all(got <= k.upper + 1e-12) and np.all(got >= k.lower - 1e-12)


def test_bad_urdf_is_one_line_naming_the_joint(tmp_path):
    text = open(os.path.join(_need(IIWA), "arm", "robot.urdf")).read()
    bad = tmp_path / "arm"
    bad.mkdir()
    os.symlink(os.path.join(IIWA, "arm", "meshes"), bad / "meshes")
    (bad / "robot.urdf").write_text(text.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>', 1))
    with pytest.raises(lt.Error, match="joint 'joint1': axis"):
        lt.Arm.from_urdf(str(bad / "robot.urdf"))


def test_tracking_the_snake_urdf_gives_joint_angles_within_degrees(snake_urdf_seq, tmp_path):
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "linktrack.cli", "track", snake_urdf_seq, "--out", str(out),
                        "--frames", "0:12", "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    names, frames, q = _read_joints(str(out / "joints.csv"))
    gnames, gframes, gq = _read_joints(os.path.join(SNAKE, "gt_joints.csv"))
    assert names == gnames and list(frames) == list(range(12))
    err = np.degrees(np.abs(q - gq[frames]))
    # The base and the first joints are in view all along: a few degrees at most.
    assert np.median(err[:, :6]) < 3.0, err[:, :6]
    assert np.median(err) < 6.0
    # Every joint within its limits at every frame.
    k = lt.Arm.load(os.path.join(SNAKE, "arm", "robot.urdf")).kinematics
    assert np.all(q <= k.upper + 1e-9) and np.all(q >= k.lower - 1e-9)


def test_step_gives_joints_in_the_tracker_order(snake_urdf_seq):
    seq = lt.Sequence.open(snake_urdf_seq)
    tr = lt.Tracker(seq.arm, seq.camera)
    tr.reset(np.stack([seq.initial_poses[n] for n in seq.arm.link_names]), 0, seq.fps)
    s = tr.step(seq.image(0), seq.camera_poses[0])
    assert tr.joint_names == seq.arm.kinematics.dof_names
    assert s["joints"].shape == (16,)
    # The link poses are the forward kinematics of the joints.
    np.testing.assert_allclose(seq.arm.kinematics.forward(s["joints"]), s["poses"], atol=1e-9)
    cone = lt.Tracker(lt.Arm.load(os.path.join(SNAKE, "arm", "arm.json")), seq.camera)
    assert cone.joint_names == []


def test_cli_track_video_with_a_urdf_arm(tmp_path):
    src = _need(IIWA)
    seq = lt.Sequence.open(src)
    video = str(tmp_path / "clip.avi")
    frames = 5
    writer = lt._core.VideoWriter(video, seq.fps, seq.camera.width, seq.camera.height)
    for f in range(frames):
        writer.write(seq.image(f))
    writer.close()
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "linktrack.cli", "track", video, "--arm", os.path.join(src, "arm", "robot.urdf"),
                        "--calibration", os.path.join(src, "sequence.json"),
                        "--initial-poses", os.path.join(src, "initial_link_poses.json"),
                        "--camera-poses", os.path.join(src, "camera_poses.txt"), "--out", str(out), "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    names, got_frames, q = _read_joints(str(out / "joints.csv"))
    assert names == seq.arm.kinematics.dof_names and list(got_frames) == list(range(frames))
    _, _, gq = _read_joints(seq.ground_truth_joints)
    # The first four joints (the big links, in view) within a few degrees through the video codec.
    assert np.median(np.degrees(np.abs(q[:, :4] - gq[:frames, :4]))) < 4.0
