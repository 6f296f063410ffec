"""The template engine through Python: oriented matching with the edge stage's directions."""
from __future__ import annotations

import os

import numpy as np
import pytest

import linktrack
from conftest import SAMPLE
from linktrack import _core


@pytest.fixture(scope="module")
def scene():
    if not os.path.isfile(os.path.join(SAMPLE, "sequence.json")):
        pytest.skip("../shared is absent: the sample sequence cannot be checked")
    seq = linktrack.Sequence.open(SAMPLE)
    edges = linktrack.EdgeExtractor(seq.camera, directions=True).process(seq.image(10))
    T_cam_world = np.linalg.inv(seq.camera_poses[10])
    hyps = np.stack([
        linktrack.viewpoint_hypotheses(T_cam_world @ seq.ground_truth[n][10], link.mesh.centre, 2, 2, 2.0)
        for n, link in zip(seq.arm.link_names, seq.arm.links)])
    return seq, edges, hyps


def test_edge_directions_are_unit_tangents(scene):
    seq, edges, _ = scene
    d = edges["direction"]
    assert d.shape == (seq.camera.height, seq.camera.width, 2) and d.dtype == np.float32
    norm = np.linalg.norm(d, axis=2)
    within = edges["distance"] < 50.0  # max_distance_px: beyond it no edge is the nearest, (0, 0)
    assert within.mean() > 0.9  # the sample has edges nearly everywhere near
    np.testing.assert_allclose(norm[within], 1.0, atol=1e-4)
    beyond = norm[edges["distance"] > 50.0 - 1e-6]
    assert ((beyond < 1e-4) | (np.abs(beyond - 1.0) < 1e-4)).all()  # exactly at the clamp: either
    assert "direction" not in linktrack.EdgeExtractor(seq.camera).process(seq.image(10))


def test_edges_in_a_region_are_the_whole_images_there(scene):
    """The region the tracker asks for: the whole image's edges inside (away from its border), none outside."""
    seq, edges, _ = scene
    ex = linktrack.EdgeExtractor(seq.camera, directions=True)
    part = ex.process(seq.image(10), roi=(151, 40, 297, 400))
    inside = (slice(70, 410), slice(181, 418))  # 30 px in from the region's border
    np.testing.assert_array_equal(part["edges"][inside], edges["edges"][inside])
    assert not part["edges"][:, :151].any() and not part["edges"][:40].any()
    assert (part["distance"][:, 448:] == 50.0).all() and not part["direction"][440:].any()
    np.testing.assert_array_equal(part["grey"], edges["grey"])  # grey stays whole
    with pytest.raises(linktrack.Error, match="roi"):
        ex.process(seq.image(10), roi=(0, 0, -5, 10))


def test_oriented_scores_keep_fewer_inliers_and_the_device_agrees(scene):
    seq, edges, hyps = scene
    cpu = linktrack.TemplateEngine(seq.arm, seq.camera, device="cpu", orientation_deg=30.0)
    plain = cpu.score(edges["distance"], hyps)
    oriented = cpu.score(edges["distance"], hyps, direction=edges["direction"])
    assert np.array_equal(plain["samples"], oriented["samples"])
    assert np.all(oriented["inliers"] <= plain["inliers"])
    assert oriented["inliers"].sum() < 0.9 * plain["inliers"].sum()
    assert oriented["inliers"].sum() > 0.3 * plain["inliers"].sum()
    try:
        dev = linktrack.TemplateEngine(seq.arm, seq.camera, orientation_deg=30.0)
    except _core.DeviceError as e:
        pytest.skip(f"no Vulkan device: {e}")
    on_device = dev.score(edges["distance"], hyps, direction=edges["direction"])
    total = int(oriented["samples"].sum())
    assert np.abs(on_device["inliers"] - oriented["inliers"]).sum() <= total // 1000


def test_direction_of_the_wrong_shape_is_named(scene):
    seq, edges, hyps = scene
    cpu = linktrack.TemplateEngine(seq.arm, seq.camera, device="cpu")
    with pytest.raises(ValueError, match="direction: expected float32"):
        cpu.score(edges["distance"], hyps, direction=edges["direction"][:, :, 0])
