"""Arm models (linktrack.armgen) and forward kinematics (linktrack.kinematics)."""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

import linktrack
from linktrack import armgen
from linktrack import kinematics as kin


@pytest.fixture(scope="module")
def arm_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("arm")
    linktrack.make_snake_arm(str(d))
    return d


def signed_volumes(mesh) -> np.ndarray:
    """Signed volume of each connected part of a mesh (positive: outward normals)."""
    v = mesh.vertices.astype(np.float64)
    t = mesh.triangles
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]]])
    g = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(len(v), len(v)))
    _, comp = connected_components(g, directed=False)
    vol = np.einsum("ij,ij->i", v[t[:, 0]], np.cross(v[t[:, 1]], v[t[:, 2]])) / 6
    return np.bincount(comp[t[:, 0]], weights=vol)


def test_meshes_closed_outward_and_sized(arm_dir):
    arm = linktrack.Arm.from_json(str(arm_dir / "arm.json"))
    assert len(arm) == 8 and arm.name == "snake8"
    for link in arm.links:
        mesh = linktrack.Mesh.load(str(arm_dir / "meshes" / f"{link.name}.stl"))
        table = mesh.segment_table()
        assert np.all(table["face_count"] == 2), f"{link.name}: border or non-manifold edges"
        assert mesh.degenerate_triangles == 0
        assert 600 <= len(mesh.triangles) <= 1500
        vols = signed_volumes(mesh)
        assert len(vols) >= 4 and np.all(vols > 0), f"{link.name}: a part has inward normals: {vols}"
        # The stored normals agree with the winding (right-hand rule).
        v, t = mesh.vertices.astype(np.float64), mesh.triangles
        n = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
        assert np.all(np.sum(n * mesh.normals, 1) > 0)
        # Joint points as specified: frame at the link centre, axis along z.
        np.testing.assert_allclose(link.proximal, [0, 0, -0.044])
        np.testing.assert_allclose(link.distal, [0, 0, 0.044])
        assert 0.042 <= mesh.diameter < 0.13


def test_housing_breaks_the_roll_symmetry(arm_dir):
    mesh = linktrack.Mesh.load(str(arm_dir / "meshes" / "link0.stl"))
    v = mesh.vertices
    # link0's housing sits on +x: the mesh reaches farther on +x than on -x.
    assert v[:, 0].max() > -v[:, 0].min() + 0.005
    link1 = linktrack.Mesh.load(str(arm_dir / "meshes" / "link1.stl")).vertices
    assert link1[:, 1].max() > -link1[:, 1].min() + 0.005  # the next one turned by 90 deg


def test_other_arm_in_one_call(tmp_path):
    path = linktrack.make_snake_arm(str(tmp_path), n_links=6, link_length=0.12, tube_diameter=0.04,
                                    flange_diameter=0.056, max_bend_deg=[20, 25, 20, 25, 20], name="snake6",
                                    base_world=(0.0, 0.0, -0.08), fork=False)
    arm = linktrack.Arm.from_json(path)
    assert len(arm) == 6 and arm.name == "snake6"
    assert [j.max_bend_deg for j in arm.joints] == [20, 25, 20, 25, 20]
    np.testing.assert_allclose(arm.base_world, [0, 0, -0.08])
    assert all(abs(l.length - 0.12) < 1e-12 for l in arm.links)
    with pytest.raises(ValueError, match="max_bend_deg"):
        linktrack.make_snake_arm(str(tmp_path / "bad"), n_links=3, max_bend_deg=[10, 20, 30])
    with pytest.raises(ValueError, match="flange"):
        linktrack.make_snake_arm(str(tmp_path / "bad2"), tube_diameter=0.05, flange_diameter=0.04)


def world_vertices(arm, angles):
    T = kin.forward_kinematics(arm, angles)
    return [l.mesh.vertices.astype(np.float64) @ T[i, :3, :3].T + T[i, :3, 3] for i, l in enumerate(arm.links)]


def test_frame_offset_and_scale_give_the_same_world_geometry(tmp_path, rng):
    ref = linktrack.Arm.from_json(linktrack.make_snake_arm(str(tmp_path / "ref"), n_links=4))
    off = linktrack.Arm.from_json(linktrack.make_snake_arm(str(tmp_path / "off"), n_links=4,
                                                           frame_offset=(0.012, -0.007, 0.03)))
    mm = linktrack.Arm.from_json(linktrack.make_snake_arm(str(tmp_path / "mm"), n_links=4, scale=0.001,
                                                          frame_offset=(0.0, 0.01, -0.02)))
    meta = json.loads((tmp_path / "mm" / "arm.json").read_text())
    assert meta["links"][0]["scale"] == 0.001
    raw = (tmp_path / "mm" / "meshes" / "link0.stl").read_bytes()
    corners = np.frombuffer(raw[84:], dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])["v"]
    assert np.abs(corners).max() > 20  # millimetres in the file
    np.testing.assert_allclose(off.links[0].proximal, [-0.012, 0.007, -0.074])
    angles = kin.smooth_trajectory(ref, 3, 30.0, seed=int(rng.integers(1 << 30)))[2]
    a = world_vertices(ref, angles)
    for other in (off, mm):
        b = world_vertices(other, angles)
        for va, vb in zip(a, b):
            assert va.shape == vb.shape
            np.testing.assert_allclose(np.sort(va, 0), np.sort(vb, 0), atol=2e-6)


def test_lathe_and_box_are_closed_and_outward():
    for v, f in (armgen.cylinder(0.01, -0.02, 0.03, 12), armgen.box((0, 0, 0), (1, 2, 3)),
                 armgen.lathe(np.array([[0, 0], [1, 0], [0.5, 1], [0, 2]]), 7)):
        vol = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6
        assert vol > 0
        e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), 1)
        _, counts = np.unique(e, axis=0, return_counts=True)
        assert np.all(counts == 2)
    with pytest.raises(ValueError, match="axis"):
        armgen.lathe(np.array([[1, 0], [1, 1]]), 8)


# --------------------------------------------------------------------------
# Kinematics

@pytest.mark.parametrize("speed", [1.0, 3.0])
def test_joints_meet_and_bends_stay_within_limits(arm_dir, rng, speed):
    arm = linktrack.Arm.from_json(str(arm_dir / "arm.json"))
    seed = int(rng.integers(1 << 30))
    angles = kin.smooth_trajectory(arm, 300, 30.0, seed=seed, speed=speed, bend_fraction=0.8)
    T = kin.forward_kinematics(arm, angles, base_yaw=0.7)
    assert T.shape == (300, 8, 4, 4)
    R = T[..., :3, :3]
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    prox, dist = kin.joint_points_world(arm, T)
    for j in arm.joints:
        assert np.abs(dist[:, j.parent] - prox[:, j.child]).max() < 1e-9
    assert np.abs(prox[:, arm.base_link] - arm.base_world).max() < 1e-12
    bends = kin.bend_angles_deg(arm, T)
    limits = np.array([0] + [j.max_bend_deg for j in arm.joints])
    assert np.all(bends <= limits + 1e-9)
    assert bends.max() > 0.5 * limits.max()  # it does move
    # The bend equals the length of the (a_x, a_y) vector.
    np.testing.assert_allclose(bends[:, 1:], np.degrees(np.hypot(angles[:, 1:, 0], angles[:, 1:, 1])), atol=1e-6)
    # Smooth: no jumps between frames, and faster with a higher speed.
    step = np.abs(np.diff(angles, axis=0)).max()
    assert step < np.radians(3.0) * speed


def test_trajectory_is_deterministic_and_hangs_down(arm_dir):
    arm = linktrack.Arm.from_json(str(arm_dir / "arm.json"))
    a = kin.smooth_trajectory(arm, 50, 30.0, seed=5)
    np.testing.assert_array_equal(a, kin.smooth_trajectory(arm, 50, 30.0, seed=5))
    assert not np.array_equal(a, kin.smooth_trajectory(arm, 50, 30.0, seed=6))
    rest = kin.forward_kinematics(arm, np.zeros((8, 3)))
    prox, dist = kin.joint_points_world(arm, rest)
    np.testing.assert_allclose(dist[-1], [0, 0, -0.05 - 8 * 0.088], atol=1e-12)
    # Like the shared sample: the link's z axis points down, link0's origin at z = mount - L/2.
    np.testing.assert_allclose(rest[0, :3, 2], [0, 0, -1], atol=1e-12)
    assert rest[0, 2, 3] == pytest.approx(-0.05 - 0.044)
    assert kin.Chain.from_arm(arm).tip() == 7


def test_kinematics_of_a_tree_and_bad_shapes(tmp_path):
    # A Y-shaped arm: link0 carries link1 and link2; link2 carries link3 (the farthest leaf).
    linktrack.make_snake_arm(str(tmp_path), n_links=4)
    j = json.loads((tmp_path / "arm.json").read_text())
    j["joints"] = [{"parent": "link0", "child": "link1", "max_bend_deg": 30},
                   {"parent": "link0", "child": "link2", "max_bend_deg": 30},
                   {"parent": "link2", "child": "link3", "max_bend_deg": 30}]
    (tmp_path / "arm.json").write_text(json.dumps(j))
    arm = linktrack.Arm.from_json(str(tmp_path / "arm.json"))
    chain = kin.Chain.from_arm(arm)
    assert chain.tip() == 3
    T = kin.forward_kinematics(chain, kin.smooth_trajectory(chain, 20, 30.0, seed=1))
    assert kin.joint_gaps(chain, T).max() < 1e-9
    with pytest.raises(ValueError, match="angles of shape"):
        kin.forward_kinematics(chain, np.zeros((3, 3)))
