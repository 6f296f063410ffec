"""The data model through Python: names other code relies on, the sample
sequence, and bad input raising Python exceptions with clear messages."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import linktrack
from conftest import binary_stl, cube_corners


def test_vulkan_devices_lists_lavapipe():
    devices = linktrack.vulkan_devices()
    assert any(d["type"] == "cpu" and "llvmpipe" in d["name"] for d in devices), devices
    assert linktrack.vulkan_selftest("llvmpipe").startswith("llvmpipe")


def test_sample_sequence(sample_dir):
    seq = linktrack.Sequence.open(sample_dir)
    assert seq.frames == 60 and seq.fps == 30.0
    assert seq.camera_poses.shape == (60, 4, 4)
    assert len(seq.arm) == 8 and seq.arm.link_names[0] == "link0"
    gt = seq.ground_truth
    assert set(gt) == set(seq.arm.link_names) and gt["link3"].shape == (60, 4, 4)
    for name, T0 in seq.initial_poses.items():
        np.testing.assert_allclose(gt[name][0], T0, atol=1e-6)
    arm = seq.arm
    for j in arm.joints:
        p, c = arm.links[j.parent], arm.links[j.child]
        d = gt[p.name][:, :3, :3] @ p.distal + gt[p.name][:, :3, 3]
        q = gt[c.name][:, :3, :3] @ c.proximal + gt[c.name][:, :3, 3]
        assert np.linalg.norm(d - q, axis=1).max() < 1e-3
    im = seq.image(0)
    assert im.shape == (480, 640, 3) and im.dtype == np.uint8
    cam = seq.camera
    assert cam.K.shape == (3, 3) and cam.width == 640
    # Camera projection agrees with K for a point on the axis.
    np.testing.assert_allclose(cam.project(np.array([[0.0, 0.0, 1.0]])), [[cam.K[0, 2], cam.K[1, 2]]])


def test_camera_constructor_and_mesh_tables(tmp_path):
    cam = linktrack.Camera(np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]), [0.0] * 5, 640, 480)
    assert cam.project(np.array([[0.1, 0.0, 1.0]]))[0, 0] == pytest.approx(370.0)
    p = tmp_path / "c.stl"
    p.write_bytes(binary_stl(cube_corners(0.1)))
    m = linktrack.Mesh.load(str(p))
    assert m.vertices.shape == (8, 3) and m.triangles.shape == (12, 3)
    t = m.segment_table()
    assert t["endpoints"].shape == (18, 2) and (np.abs(t["dihedral_deg"] - 90) < 1e-3).sum() == 12


# --- bad input through Python --------------------------------------------------

def test_bad_mesh_inputs(tmp_path):
    data = binary_stl(cube_corners())
    (tmp_path / "t.stl").write_bytes(data[:-17])
    with pytest.raises(linktrack.Error, match="truncated binary STL"):
        linktrack.Mesh.load(str(tmp_path / "t.stl"))
    more = bytearray(data)
    more[80:84] = (20).to_bytes(4, "little")
    (tmp_path / "m.stl").write_bytes(bytes(more))
    with pytest.raises(ValueError, match="header announces 20 triangles but the file holds 12"):
        linktrack.Mesh.load(str(tmp_path / "m.stl"))
    (tmp_path / "a.stl").write_text("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                                    "vertex 0 1 0\nendfacet\nendsolid x\n")
    with pytest.raises(linktrack.Error, match="line 7: missing 'endloop'"):
        linktrack.Mesh.load(str(tmp_path / "a.stl"))
    c = cube_corners()
    c[0, 0] = np.nan
    (tmp_path / "n.stl").write_bytes(binary_stl(c))
    with pytest.raises(linktrack.Error, match="NaN or Inf"):
        linktrack.Mesh.load(str(tmp_path / "n.stl"))
    (tmp_path / "e.stl").write_bytes(binary_stl(np.zeros((0, 3))))
    with pytest.raises(linktrack.Error, match="mesh is empty"):
        linktrack.Mesh.load(str(tmp_path / "e.stl"))
    with pytest.raises(FileNotFoundError, match="nothere.stl"):
        linktrack.Mesh.load(str(tmp_path / "nothere.stl"))


def _arm(tmp_path, **over):
    (tmp_path / "cube.stl").write_bytes(binary_stl(cube_corners(0.05)))
    arm = {"format": "linkarm/1", "links": [
        {"name": "a", "mesh": "cube.stl", "proximal": [0, 0, 0], "distal": [0, 0, 0.05]},
        {"name": "b", "mesh": "cube.stl", "proximal": [0, 0, 0], "distal": [0, 0, 0.05]}],
        "joints": [{"parent": "a", "child": "b", "max_bend_deg": 30}],
        "base": {"link": "a", "world": [0, 0, 0]}}
    arm.update(over)
    (tmp_path / "arm.json").write_text(json.dumps(arm))
    return str(tmp_path / "arm.json")


def test_bad_arm_inputs(tmp_path):
    assert linktrack.Arm.from_json(_arm(tmp_path)).num_links == 2
    with pytest.raises(linktrack.Error, match='format: expected "linkarm/1"'):
        linktrack.Arm.from_json(_arm(tmp_path, format="other"))
    with pytest.raises(linktrack.Error, match="missing key 'base'"):
        p = _arm(tmp_path)
        d = json.load(open(p))
        del d["base"]
        open(p, "w").write(json.dumps(d))
        linktrack.Arm.from_json(p)
    with pytest.raises(linktrack.Error, match=r"joints\[0\].child: unknown link 'z'"):
        linktrack.Arm.from_json(_arm(tmp_path, joints=[{"parent": "a", "child": "z"}]))
    with pytest.raises(linktrack.Error, match="cycle|own parent|two parents"):
        linktrack.Arm.from_json(_arm(tmp_path, joints=[{"parent": "a", "child": "b"}, {"parent": "b", "child": "b"}]))
    with pytest.raises(FileNotFoundError, match=r"links\[0\].mesh: file not found"):
        linktrack.Arm.from_json(_arm(tmp_path, links=[{"name": "a", "mesh": "gone.stl", "proximal": [0, 0, 0],
                                                       "distal": [0, 0, 1]}], joints=[]))


def test_bad_tum_and_sequence(tmp_path, sample_dir):
    (tmp_path / "s.txt").write_text("0.0 1 2 3 0 0 0 1\n0.1 1 2 3\n")
    with pytest.raises(linktrack.Error, match="s.txt: line 2: expected 8 fields"):
        linktrack.read_tum(str(tmp_path / "s.txt"), 30.0)
    (tmp_path / "x.txt").write_text("0.0 1 2 x 0 0 0 1\n")
    with pytest.raises(linktrack.Error, match="field 4 'x' is not a number"):
        linktrack.read_tum(str(tmp_path / "x.txt"), 30.0)
    # A copy of the sample whose images are missing or of the wrong size.
    import shutil
    seq = tmp_path / "seq"
    shutil.copytree(sample_dir, seq)
    os.chmod(seq, 0o755)
    for root, dirs, files in os.walk(seq):
        for d in dirs:
            os.chmod(os.path.join(root, d), 0o755)
        for f in files:
            os.chmod(os.path.join(root, f), 0o644)
    os.remove(seq / "rgb" / "000007.jpg")
    # A dropped frame is that frame's problem (the tracker reports and skips it), not the sequence's.
    opened = linktrack.Sequence.open(str(seq))
    with pytest.raises(FileNotFoundError, match="000007.jpg: image not found"):
        opened.image(7)
    shutil.copy(seq / "rgb" / "000006.jpg", seq / "rgb" / "000007.jpg")
    d = json.load(open(seq / "sequence.json"))
    d["camera"]["width"] = 320
    d["camera"]["K"][0][2] = 159.5
    (seq / "sequence.json").write_text(json.dumps(d))
    with pytest.raises(linktrack.Error, match="image is 640x480, the camera in sequence.json is 320x480"):
        linktrack.Sequence.open(str(seq))


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "linktrack.cli", *args], capture_output=True, text=True)


def test_cli_help_and_clean_errors(tmp_path):
    r = _cli("--help")
    assert r.returncode == 0 and "devices" in r.stdout and "demo" in r.stdout
    r = _cli("demo", "--sequence", str(tmp_path / "missing"))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "sequence file not found" in r.stderr
