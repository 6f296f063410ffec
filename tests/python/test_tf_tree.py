"""tf_tree: chains composed in the right order, interpolation between messages, no extrapolation."""
from __future__ import annotations

import numpy as np
import pytest

from linktrack.tf_tree import TfTree, matrix_to_quat, quat_to_matrix, slerp, transform


def _random_pose(rng):
    q = rng.normal(size=4)
    return transform(rng.normal(size=3), q / np.linalg.norm(q))


def test_quaternions_round_trip(rng):
    for _ in range(50):
        T = _random_pose(rng)
        assert np.allclose(quat_to_matrix(matrix_to_quat(T[:3, :3])), T[:3, :3], atol=1e-12)
    # The branches of Shepperd's method: half turns about each axis.
    for R in (np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])):
        assert np.allclose(quat_to_matrix(matrix_to_quat(R)), R, atol=1e-12)


def test_a_chain_is_composed_parent_to_child_and_inverted_where_walked_backwards(rng):
    A, B, C = (_random_pose(rng) for _ in range(3))
    tree = TfTree()
    tree.add("world", "rig", 0, A[:3, 3], matrix_to_quat(A[:3, :3]), static=True)
    tree.add("rig", "camera", 0, B[:3, 3], matrix_to_quat(B[:3, :3]), static=True)
    tree.add("world", "marker", 0, C[:3, 3], matrix_to_quat(C[:3, :3]), static=True)
    assert tree.path("world", "camera") == ["world", "rig", "camera"]
    assert np.allclose(tree.lookup("world", "camera", 5), A @ B, atol=1e-12)
    assert np.allclose(tree.lookup("camera", "world", 5), np.linalg.inv(A @ B), atol=1e-12)
    # Through the common parent: camera -> rig -> world -> marker.
    assert np.allclose(tree.lookup("camera", "marker", 5), np.linalg.inv(A @ B) @ C, atol=1e-12)


def test_dynamic_links_are_interpolated_and_not_extrapolated():
    tree = TfTree()
    q0 = np.array([0.0, 0.0, 0.0, 1.0])
    q1 = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])  # 90 degrees about z
    tree.add("world", "rig", 1_000, [0, 0, 0], q0)
    tree.add("world", "rig", 3_000, [2, 0, 0], q1)
    T = tree.lookup("world", "rig", 2_000)
    assert np.allclose(T[:3, 3], [1, 0, 0])
    angle = np.degrees(np.arctan2(T[1, 0], T[0, 0]))
    assert angle == pytest.approx(45.0)
    assert np.array_equal(tree.lookup("world", "rig", 3_000), transform([2, 0, 0], q1))  # a message's own stamp
    for outside in (999, 3_001):
        with pytest.raises(LookupError, match="outside its messages"):
            tree.lookup("world", "rig", outside)


def test_no_path_names_the_frames_it_has():
    tree = TfTree()
    tree.add("world", "rig", 0, [0, 0, 0], [0, 0, 0, 1], static=True)
    tree.add("odom", "base", 0, [0, 0, 0], [0, 0, 0, 1], static=True)
    assert tree.path("world", "base") is None
    with pytest.raises(LookupError, match="frames: base, odom, rig, world"):
        tree.lookup("world", "base", 0)


def test_slerp_takes_the_shorter_arc():
    q0 = np.array([0.0, 0.0, 0.0, 1.0])
    q1 = -np.array([0.0, 0.0, np.sin(np.pi / 8), np.cos(np.pi / 8)])  # 45 degrees, given with the other sign
    R = quat_to_matrix(slerp(q0, q1, 0.5))
    assert np.degrees(np.arctan2(R[1, 0], R[0, 0])) == pytest.approx(22.5)
