"""Synthetic sequences (linktrack.synth): the same checks as the independent sample, determinism,
scenarios, options and the command line."""
from __future__ import annotations

import filecmp
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import linktrack
from linktrack import evaluation as E
from linktrack import kinematics as kin
from linktrack import synth

from conftest import SAMPLE

needs_renderer = pytest.mark.skipif(not hasattr(linktrack, "Renderer"), reason="this build has no linktrack.Renderer")

SMALL = dict(frames=12, width=320, height=240, progress=False)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    if not hasattr(linktrack, "Renderer"):
        pytest.skip("this build has no linktrack.Renderer")
    out = str(tmp_path_factory.mktemp("synth") / "seq")
    synth.generate(out, seed=11, scenario="occluder,leaving", **SMALL)
    return out


@pytest.fixture(params=["sample", "generated"])
def any_sequence(request):
    if request.param == "sample":
        if not os.path.isfile(os.path.join(SAMPLE, "sequence.json")):
            pytest.skip("../shared is absent: the sample sequence cannot be checked")
        return SAMPLE
    return request.getfixturevalue("generated")


def test_sequence_checks_like_the_sample(any_sequence):
    """The assertions that hold for the independent sample hold for ours."""
    seq = linktrack.Sequence.open(any_sequence)
    arm = seq.arm
    gt = seq.ground_truth
    assert gt is not None and set(gt) == set(arm.link_names)
    assert seq.camera_poses.shape == (seq.frames, 4, 4)
    for name, T0 in seq.initial_poses.items():
        np.testing.assert_allclose(gt[name][0], T0, atol=1e-6)
    for j in arm.joints:
        p, c = arm.links[j.parent], arm.links[j.child]
        d = gt[p.name][:, :3, :3] @ p.distal + gt[p.name][:, :3, 3]
        q = gt[c.name][:, :3, :3] @ c.proximal + gt[c.name][:, :3, 3]
        assert np.linalg.norm(d - q, axis=1).max() < 1e-3
    base = arm.links[arm.base_link]
    mount = gt[base.name][:, :3, :3] @ base.proximal + gt[base.name][:, :3, 3]
    assert np.linalg.norm(mount - arm.base_world, axis=1).max() < 1e-3
    T = np.stack([gt[n] for n in arm.link_names], 1)
    limits = np.zeros(len(arm))
    for j in arm.joints:
        limits[j.child] = j.max_bend_deg
    assert np.all(kin.bend_angles_deg(arm, T) <= limits + 1e-6)
    for f in (0, seq.frames - 1):
        im = seq.image(f)
        assert im.shape == (seq.camera.height, seq.camera.width, 3) and im.dtype == np.uint8
    meta = json.load(open(os.path.join(seq.dir, "sequence.json")))["meta"]
    assert {"generator", "scenario", "seed"} <= set(meta)
    # The camera sees the arm's main part, as in the sample.
    vis = E.visible_fraction(seq)
    assert vis[arm.link_names[0]].mean() > 0.5 and vis[arm.link_names[1]].mean() > 0.5


def test_generated_scene_details(generated):
    seq = linktrack.Sequence.open(generated)
    meta = json.load(open(os.path.join(generated, "sequence.json")))["meta"]
    assert meta["scenarios"] == ["basic", "occluder", "leaving"] and meta["seed"] == 11
    assert meta["generator"] == "linktrack synth"
    # The occluder hides part of the arm at some frames; visibility.csv says where.
    assert meta["occluded_pixel_fraction"] > 0
    rows = open(os.path.join(generated, "visibility.csv")).read().splitlines()
    assert rows[0] == "frame,link,vertex_fraction,pixels,unoccluded_pixels" and len(rows) == 1 + 12 * 8
    vals = np.array([[float(x) for x in r.split(",")[2:]] for r in rows[1:]])
    assert np.all(vals[:, 1] <= vals[:, 2]) and np.any(vals[:, 1] < vals[:, 2])
    objects = json.load(open(os.path.join(generated, "extras", "objects.json")))["objects"]
    assert [o["name"] for o in objects] == ["body", "occluder"]
    occ = linktrack.read_tum(os.path.join(generated, "extras", "occluder.txt"), seq.fps)
    assert len(occ) == seq.frames
    # The camera pose sits on the ring, looking towards the body's axis.
    T = seq.camera_poses
    np.testing.assert_allclose(np.hypot(T[:, 0, 3], T[:, 1, 3]), 0.36, atol=1e-6)
    np.testing.assert_allclose(T[:, 2, 3], -0.12, atol=1e-6)
    inward = -T[:, :2, 3] / np.linalg.norm(T[:, :2, 3], axis=1, keepdims=True)
    assert np.all(np.sum(T[:, :2, 2] * inward, 1) > 0.5)
    assert np.all(T[:, 2, 1] < 0)  # image down is world down


def test_leaving_takes_the_distal_links_out_of_view(tmp_path):
    if not hasattr(linktrack, "Renderer"):
        pytest.skip("this build has no linktrack.Renderer")
    common = dict(seed=4, frames=20, width=160, height=120, progress=False, noise=0.0, blur=0.0)
    basic = str(tmp_path / "basic")
    leaving = str(tmp_path / "leaving")
    synth.generate(basic, **common)
    synth.generate(leaving, scenario="leaving", **common)
    vb, vl = E.visible_fraction(basic), E.visible_fraction(leaving)
    assert np.sum(vl["link7"] < 0.5) >= np.sum(vb["link7"] < 0.5) + 5
    assert np.all(vl["link0"][8:12] > 0.5)  # the main part stays in view
    # Same seed, same arm motion: the scenarios change the camera, not the arm.
    gb, gl = linktrack.Sequence.open(basic).ground_truth, linktrack.Sequence.open(leaving).ground_truth
    np.testing.assert_array_equal(gb["link5"], gl["link5"])


@needs_renderer
def test_same_seed_same_bytes(tmp_path):
    opts = dict(frames=3, width=160, height=120, progress=False, scenario="clutter,lighting")
    a, b, c = (str(tmp_path / k) for k in "abc")
    synth.generate(a, seed=7, **opts)
    synth.generate(b, seed=7, **opts)
    synth.generate(c, seed=8, **opts)
    for f in range(3):
        name = f"rgb/{f:06d}.png"
        assert filecmp.cmp(os.path.join(a, name), os.path.join(b, name), shallow=False)
    for name in ("camera_poses.txt", "gt/link4.txt", "initial_link_poses.json", "arm/meshes/link2.stl"):
        assert filecmp.cmp(os.path.join(a, name), os.path.join(b, name), shallow=False), name
    assert not filecmp.cmp(os.path.join(a, "rgb/000001.png"), os.path.join(c, "rgb/000001.png"), shallow=False)


@needs_renderer
def test_other_arm_jpeg_and_static_background(tmp_path):
    arm = linktrack.make_snake_arm(str(tmp_path / "arm6"), n_links=6, link_length=0.11, tube_diameter=0.036,
                                   flange_diameter=0.05, max_bend_deg=20.0, name="snake6", scale=0.001,
                                   frame_offset=(0.0, 0.005, 0.01))
    from PIL import Image
    photo = str(tmp_path / "photo.png")
    Image.fromarray((np.indices((90, 120)).sum(0) % 50 * 5).astype(np.uint8)).save(photo)
    out = str(tmp_path / "seq")
    synth.generate(out, arm=os.path.dirname(arm), frames=4, width=160, height=120, progress=False, jpeg=True,
                   background=photo, static_background=True, scenario="fast,rig")
    seq = linktrack.Sequence.open(out)
    assert len(seq.arm) == 6 and seq.arm.links[0].scale == 0.001
    assert os.path.isfile(os.path.join(out, "rgb", "000003.jpg"))
    gt = seq.ground_truth
    T = np.stack([gt[n] for n in seq.arm.link_names], 1)
    assert kin.joint_gaps(seq.arm, T).max() < 1e-6
    assert np.all(kin.bend_angles_deg(seq.arm, T) <= 20.0 + 1e-6)


def test_bad_options(tmp_path):
    with pytest.raises(ValueError, match="unknown scenario"):
        synth.generate(str(tmp_path / "x"), scenario="basic,storm")
    with pytest.raises(ValueError, match="unknown option"):
        synth.generate(str(tmp_path / "x"), frame=3)
    with pytest.raises(ValueError, match="frames"):
        synth.generate(str(tmp_path / "x"), frames=0)
    assert synth.parse_scenarios("rig, occluder") == ("basic", "occluder", "rig")


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "linktrack.cli", *args], capture_output=True, text=True)


def test_cli_synth_help_documents_the_options():
    p = run_cli("synth", "--help")
    assert p.returncode == 0
    for flag in ("--frames", "--fps", "--width", "--height", "--fx", "--seed", "--arm", "--links", "--scenario",
                 "--arm-type", "--tube-diameter", "--arm-model", "--dist", "--iiwa-template",
                 "--background", "--noise", "--blur", "--jpeg", "--ring-radius", "--ring-height", "--device"):
        assert flag in p.stdout, flag
    for scen in synth.SCENARIOS:
        assert scen in p.stdout
    assert "default: 200" in p.stdout


def test_cli_synth_bad_input(tmp_path):
    p = run_cli("synth", str(tmp_path / "out"), "--arm", str(tmp_path / "missing"), "--frames", "2")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "not found" in p.stderr


@needs_renderer
def test_replacing_a_sequence_with_its_own_arm_and_refusing_other_folders(tmp_path):
    out = str(tmp_path / "seq")
    opts = dict(frames=2, width=96, height=72, progress=False)
    synth.generate(out, links=3, **opts)
    synth.generate(out, arm=os.path.join(out, "arm"), **opts)  # --arm inside the folder being replaced
    assert len(linktrack.Sequence.open(out).arm) == 3
    other = tmp_path / "photos"
    other.mkdir()
    (other / "keep.txt").write_text("not a sequence")
    with pytest.raises(ValueError, match="holds no sequence"):
        synth.generate(str(other), **opts)
    assert (other / "keep.txt").exists()


# --------------------------------------------------------------------------
# URDF arms

TINY = dict(frames=5, width=160, height=120, progress=False)
IIWA = os.path.join(os.path.dirname(SAMPLE), "sample-iiwa", "arm", "robot.urdf")


def _fk_matches_ground_truth(seq) -> np.ndarray:
    """FK of gt_joints.csv against gt/: asserts 1e-6 m and returns the joint positions."""
    k = seq.arm.kinematics
    names, frames, q = E.read_joints_csv(seq.ground_truth_joints)
    assert names == k.dof_names and list(frames) == list(range(seq.frames))
    gt = seq.ground_truth
    for f in range(seq.frames):
        T = k.forward(q[f])
        for i, name in enumerate(seq.arm.link_names):
            np.testing.assert_allclose(T[i], gt[name][f], atol=1e-6, err_msg=f"{name} frame {f}")
    assert np.all(q >= np.asarray(k.lower) - 1e-9) and np.all(q <= np.asarray(k.upper) + 1e-9)
    return q


@needs_renderer
def test_snake_urdf_sequence_joints_reproduce_the_link_poses(tmp_path):
    out = str(tmp_path / "seq")
    synth.generate(out, links=4, seed=3, **TINY)
    meta = json.load(open(os.path.join(out, "sequence.json")))
    assert meta["arm"] == "arm/robot.urdf" and meta["ground_truth_joints"] == "gt_joints.csv"
    seq = linktrack.Sequence.open(out)
    k = seq.arm.kinematics
    assert k is not None and k.root_is_world
    assert k.dof_names == ["mount_x", "mount_y", "j1_x", "j1_y", "j2_x", "j2_y", "j3_x", "j3_y"]
    assert set(k.dof_types) == {"revolute"}
    np.testing.assert_allclose(k.upper, [synth.SNAKE_AXIS_LIMIT / 2] * 2 + [synth.SNAKE_AXIS_LIMIT] * 6)
    q = _fk_matches_ground_truth(seq)
    assert np.ptp(q, axis=0).min() > 0  # every joint moves
    # The cone model of the same arm: the same link frames, its joints closed, bends within 30 deg.
    cone = linktrack.Sequence.open(synth.arm_model_sequence(out, "cone"))
    assert cone.arm.kinematics is None and cone.arm.link_names == seq.arm.link_names
    assert [j.max_bend_deg for j in cone.arm.joints] == [synth.SNAKE_BEND_DEG] * 3
    gt = cone.ground_truth
    T = np.stack([gt[n] for n in cone.arm.link_names], 1)
    assert kin.joint_gaps(cone.arm, T).max() < 1e-6
    assert np.all(kin.bend_angles_deg(cone.arm, T) <= synth.SNAKE_BEND_DEG + 1e-6)
    np.testing.assert_array_equal(cone.image(2), seq.image(2))
    assert synth.arm_model_sequence(out, "urdf") == os.path.join(out, "sequence.json")


@needs_renderer
def test_arm_model_switch_names_the_cone_arm(tmp_path):
    out = str(tmp_path / "seq")
    synth.generate(out, links=3, arm_model="cone", **TINY)
    assert json.load(open(os.path.join(out, "sequence.json")))["arm"] == "arm/arm.json"
    assert linktrack.Sequence.open(out).arm.kinematics is None
    urdf = synth.arm_model_sequence(out, "urdf")
    assert os.path.basename(urdf) == "urdf.sequence.json"
    assert linktrack.Sequence.open(urdf).arm.kinematics.num_dofs == 6
    with pytest.raises(ValueError, match="unknown arm model"):
        synth.arm_model_sequence(out, "ball")
    # An arm.json given with arm= has no URDF: the sequence stays in the cone model.
    other = str(tmp_path / "other")
    synth.generate(other, arm=os.path.join(out, "arm", "arm.json"), **TINY)
    assert "ground_truth_joints" not in json.load(open(os.path.join(other, "sequence.json")))
    with pytest.raises(FileNotFoundError, match="no urdf arm model"):
        synth.arm_model_sequence(other, "urdf")
    # The arm folder of a URDF sequence: the same arm, the same joint motion for the same seed.
    again = str(tmp_path / "again")
    synth.generate(again, arm=os.path.join(out, "arm"), **TINY)
    a, b = linktrack.Sequence.open(urdf), linktrack.Sequence.open(again)
    assert b.arm.kinematics is not None
    for name in a.arm.link_names:
        np.testing.assert_array_equal(a.ground_truth[name], b.ground_truth[name])
    # Drawn in one colour (the generated snake's housings are orange): a few pixels differ, no more.
    assert np.mean(np.any(a.image(1) != b.image(1), axis=-1)) < 0.02
    # The old generator on request: no URDF, the cone model's angles.
    old = str(tmp_path / "old")
    synth.generate(old, links=3, cone_motion=True, **TINY)
    assert not os.path.exists(os.path.join(old, "arm", "robot.urdf"))
    assert json.load(open(os.path.join(old, "sequence.json")))["arm"] == "arm/arm.json"


@needs_renderer
def test_thin_and_long_snakes(tmp_path):
    out = str(tmp_path / "thin")
    synth.generate(out, links=12, tube_diameter=0.012, **TINY)
    seq = linktrack.Sequence.open(out)
    assert len(seq.arm) == 12 and seq.arm.kinematics.num_dofs == 24
    v = np.asarray(seq.arm.links[3].mesh.vertices, float)
    assert np.hypot(v[:, 0], v[:, 1]).max() < 0.02  # flanges 1.4 x 12 mm, housing and bolt: well below 30 mm
    _fk_matches_ground_truth(seq)
    with pytest.raises(ValueError, match="tube_diameter"):
        synth.generate(str(tmp_path / "x"), tube_diameter=-1.0, **TINY)
    with pytest.raises(ValueError, match="arm_type"):
        synth.generate(str(tmp_path / "x"), arm_type="scara", **TINY)


@needs_renderer
def test_iiwa_sequence_from_its_cad(tmp_path):
    if not os.path.isfile(IIWA):
        pytest.skip("../shared is absent: no iiwa template")
    out = str(tmp_path / "iiwa")
    synth.generate(out, arm_type="iiwa", iiwa_template=IIWA, scenario="fast", **TINY)
    seq = linktrack.Sequence.open(out)
    k = seq.arm.kinematics
    assert k.dof_names == [f"joint{i}" for i in range(1, 8)] and set(k.dof_types) == {"revolute"}
    assert len(os.listdir(os.path.join(out, "arm", "meshes"))) == 8
    q = _fk_matches_ground_truth(seq)
    assert np.ptp(q, axis=0).min() > 0.01
    gt = seq.ground_truth
    np.testing.assert_allclose(gt["link0"], np.repeat(gt["link0"][:1], seq.frames, 0), atol=1e-12)  # bolted on
    # The cone model: as the shared sample's arm.json (1 deg for the joints about a link's own axis).
    cone = linktrack.Sequence.open(synth.arm_model_sequence(out, "cone"))
    assert [j.max_bend_deg for j in cone.arm.joints] == [1.0, 120.0, 1.0, 120.0, 1.0, 120.0, 1.0]
    T = np.stack([gt[n] for n in cone.arm.link_names], 1)
    assert kin.joint_gaps(cone.arm, T).max() < 1e-6
    for a, b in zip(seq.arm.links, cone.arm.links):  # the cone arm's meshes in the URDF link frames
        np.testing.assert_allclose(np.asarray(a.mesh.vertices).mean(0), np.asarray(b.mesh.vertices).mean(0), atol=1e-6)
        np.testing.assert_allclose(a.proximal, b.proximal, atol=1e-9)


def test_joint_trajectory_stays_within_limits_about_its_centre():
    lo, hi = np.array([-0.2, -1.0, 0.0, -np.inf]), np.array([0.2, 2.0, 0.0, np.inf])
    q = kin.joint_trajectory(lo, hi, 400, 30.0, seed=1, rms=[0.5, 0.3, 0.3, 0.4], centre=[0, 1.5, 0, 0])
    assert q.shape == (400, 4)
    assert np.all(q >= lo) and np.all(q <= hi)
    assert np.all(q[:, 0] <= 0.95 * 0.2) and np.all(q[:, 1] <= 1.5 + 0.95 * 0.5)
    np.testing.assert_array_equal(q[:, 2], 0.0)  # no room: stays put
    assert abs(np.mean(q[:, 3])) < 0.2 and 0.2 < np.std(q[:, 3]) < 0.6
    fast = kin.joint_trajectory(lo, hi, 400, 30.0, seed=1, rms=[0.5, 0.3, 0.3, 0.4], centre=[0, 1.5, 0, 0], speed=3)
    assert np.abs(np.diff(fast[:, 3])).mean() > 2 * np.abs(np.diff(q[:, 3])).mean()
    np.testing.assert_array_equal(q, kin.joint_trajectory(lo, hi, 400, 30.0, seed=1, rms=[0.5, 0.3, 0.3, 0.4],
                                                            centre=[0, 1.5, 0, 0]))
    with pytest.raises(ValueError, match="lower <= upper"):
        kin.joint_trajectory([1.0], [0.0], 10, 30.0, rms=0.1)


def test_snake_urdf_needs_links_along_z(tmp_path):
    from linktrack import armgen
    path = linktrack.make_snake_arm(str(tmp_path / "arm"), n_links=2)
    j = json.load(open(path))
    j["links"][1]["distal"] = [0.01, 0.0, 0.044]
    json.dump(j, open(path, "w"))
    with pytest.raises(ValueError, match="link1"):
        armgen.write_snake_urdf(path, str(tmp_path / "r.urdf"), joint_limit_rad=0.3, mount_limit_rad=0.1)


def test_lens_warp_inverts_the_camera_model():
    cam = synth.camera_model(320, 240, None, synth.WIDE_DIST)
    w = synth.LensWarp(cam)
    Kr = w.render_camera.K
    assert w.render_camera.width > 320 and w.render_camera.height > 240 and not w.render_camera.dist[0]
    rows, cols = w.coords
    x, y = (cols - Kr[0, 2]) / Kr[0, 0], (rows - Kr[1, 2]) / Kr[1, 1]
    px = cam.project(np.stack([x.ravel(), y.ravel(), np.ones(x.size)], 1))
    u, v = np.meshgrid(np.arange(320.0), np.arange(240.0))
    assert np.abs(px[:, 0] - u.ravel()).max() < 1e-6 and np.abs(px[:, 1] - v.ravel()).max() < 1e-6
    assert not synth.LensWarp(synth.camera_model(320, 240)).active
    with pytest.raises(ValueError, match="cannot be inverted"):
        synth.LensWarp(synth.camera_model(320, 240, None, (-0.9, 0, 0, 0, 0)))


@needs_renderer
def test_wide_scenario_writes_its_distortion(tmp_path):
    out = str(tmp_path / "wide")
    synth.generate(out, scenario="wide", links=3, **TINY)
    seq = linktrack.Sequence.open(out)
    assert list(seq.camera.dist) == list(synth.WIDE_DIST)
    assert seq.image(0).shape == (120, 160, 3)
    custom = str(tmp_path / "custom")
    synth.generate(custom, dist="-0.1,0.01,0.001,0,0", links=3, **TINY)
    assert list(linktrack.Sequence.open(custom).camera.dist) == [-0.1, 0.01, 0.001, 0.0, 0.0]
    with pytest.raises(ValueError, match="five finite numbers"):
        synth.generate(str(tmp_path / "x"), dist="1,2", **TINY)
