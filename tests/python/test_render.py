"""The renderer through Python: shapes, dtypes and RGB order, the device path
against the C++ reference, Material/Light, and bad input raising
linktrack.Error with messages that say what was expected."""
from __future__ import annotations

import threading

import numpy as np
import pytest

import linktrack
from conftest import binary_stl, cube_corners


@pytest.fixture
def cube(tmp_path) -> linktrack.Mesh:
    p = tmp_path / "cube.stl"
    p.write_bytes(binary_stl(cube_corners(0.2) - 0.1))
    return linktrack.Mesh.load(str(p))


@pytest.fixture
def camera() -> linktrack.Camera:
    return linktrack.Camera(np.array([[150.0, 0, 79.5], [0, 150, 59.5], [0, 0, 1]]), [0.0] * 5, 160, 120)


def pose(t, rx=0.0, ry=0.0) -> np.ndarray:
    cx, sx, cy, sy = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry)
    T = np.eye(4)
    T[:3, :3] = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]]) @ np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    T[:3, 3] = t
    return T


def test_outputs_shapes_dtypes_and_rgb(camera, cube):
    r = linktrack.Renderer(camera, [cube, cube], device="cpu")
    assert r.device_name == "cpu" and r.supersample == 2 and r.num_meshes == 2
    poses = np.stack([pose([-0.12, 0, 1.0], 0.4, 0.3), pose([0.12, 0, 1.0], 0.3, 0.5)])
    bg = np.zeros((120, 160, 3), np.uint8)
    bg[..., 1] = 200  # green, RGB
    out = r.render(poses, np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), light_pos_cam=(0.0, 0.0, 0.0), background=bg)
    assert set(out) == {"image", "depth", "label"}
    assert out["image"].shape == (120, 160, 3) and out["image"].dtype == np.uint8
    assert out["depth"].shape == (120, 160) and out["depth"].dtype == np.float32
    assert out["label"].shape == (120, 160) and out["label"].dtype == np.int32
    label, image, depth = out["label"], out["image"].astype(int), out["depth"]
    assert (label == 0).sum() > 300 and (label == 1).sum() > 300
    def interior(mask):  # away from the outline, where samples of the other cube or the background mix in
        m = mask.copy()
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                m &= np.roll(np.roll(mask, dy, 0), dx, 1)
        return m

    red, blue = image[interior(label == 0)], image[interior(label == 1)]
    assert (red[:, 0] >= red[:, 2]).all() and (blue[:, 2] >= blue[:, 0]).all()  # RGB, not BGR
    assert np.median(red[:, 0]) > 100 and np.median(blue[:, 2]) > 100
    empty = label < 0
    assert np.isinf(depth[empty]).all() and np.isfinite(depth[~empty]).all()
    assert (depth[~empty] > 0.8).all() and (depth[~empty] < 1.2).all()
    # Uncovered pixels well away from the cubes keep the background exactly.
    assert (out["image"][0, 0] == [0, 200, 0]).all()
    dl = r.render_depth_labels(poses)
    assert set(dl) == {"depth", "label"}
    np.testing.assert_array_equal(dl["label"], label)
    np.testing.assert_array_equal(dl["depth"], depth)


def test_device_matches_cpu_reference(camera, cube, rng):
    meshes = [cube] * 4
    poses = np.stack([pose([rng.uniform(-0.25, 0.25), rng.uniform(-0.2, 0.2), rng.uniform(0.8, 1.5)],
                           rng.uniform(-3, 3), rng.uniform(-3, 3)) for _ in meshes])
    albedo = rng.uniform(0.1, 1.0, (4, 3))
    bg = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
    for s in (1, 2, 3):
        a = linktrack.Renderer(camera, meshes, device="cpu", supersample=s).render(poses, albedo, background=bg)
        dev = linktrack.Renderer(camera, meshes, supersample=s)
        assert dev.device_name != "cpu"
        b = dev.render(poses, albedo, background=bg)
        # Budget (see tests/cpp/render_test.cpp): labels differ only at a few edge pixels.
        covered = (a["label"] >= 0).sum()
        assert covered > 500
        assert (a["label"] != b["label"]).sum() <= 2 + 1e-3 * covered
        same = (a["label"] == b["label"]) & (a["label"] >= 0)
        np.testing.assert_allclose(b["depth"][same], a["depth"][same], rtol=1e-5)
        diff = np.abs(a["image"].astype(int) - b["image"]).max(axis=2)
        assert (diff > 3).sum() <= 2 + 1e-3 * covered


def test_material_and_light_objects(camera, cube):
    m = linktrack.Material(albedo=(0.9, 0.2, 0.1), specular=0.5, shininess=10.0)
    assert m.specular == 0.5 and np.allclose(m.albedo, [0.9, 0.2, 0.1]) and "Material" in repr(m)
    light = linktrack.Light(position_cam=(0.1, -0.2, 0.0), color=(1.0, 0.9, 0.8), ambient=0.3)
    assert light.ambient == pytest.approx(0.3) and np.allclose(light.color, [1.0, 0.9, 0.8])
    assert np.allclose(linktrack.Light().position_cam, [0, -0.3, 0]) and linktrack.Material().shininess == 32
    r = linktrack.Renderer(camera, [cube], device="cpu")
    poses = pose([0, 0, 1.0], 0.5, 0.5)[None]
    a = r.render(poses, materials=[m], light=light)
    b = r.render(poses, np.array([[0.9, 0.2, 0.1]]), light_pos_cam=(0.1, -0.2, 0.0), ambient=0.3, specular=0.5,
                 shininess=10.0, light_color=(1.0, 0.9, 0.8))
    np.testing.assert_array_equal(a["image"], b["image"])
    default = r.render(poses)  # grey 0.7 albedo, default light
    assert (default["image"][default["label"] == 0] > 0).all()


def test_bad_inputs_raise_with_clear_messages(camera, cube):
    r = linktrack.Renderer(camera, [cube, cube], device="cpu")
    two = np.stack([pose([0, 0, 1.0])] * 2)
    with pytest.raises(linktrack.Error, match=r"Renderer.render: poses: expected an \(n, 4, 4\) array, got shape \(2, 4\)"):
        r.render(np.zeros((2, 4)))
    with pytest.raises(linktrack.Error, match=r"Renderer.render_depth_labels: poses: expected \(2, 4, 4\), one pose per mesh, got \(1, 4, 4\)"):
        r.render_depth_labels(two[:1])
    with pytest.raises(linktrack.Error, match=r"albedo: expected \(2, 3\) RGB in 0..1, got \(3,\)"):
        r.render(two, np.ones(3))
    with pytest.raises(linktrack.Error, match=r"background: expected a \(120, 160, 3\) uint8 RGB array, got float64 \(120, 160, 3\)"):
        r.render(two, background=np.zeros((120, 160, 3)))
    with pytest.raises(linktrack.Error, match=r"background: expected a \(120, 160, 3\) uint8 RGB array, got uint8 \(120, 161, 3\)"):
        r.render(two, background=np.zeros((120, 161, 3), np.uint8))
    with pytest.raises(linktrack.Error, match=r"light_pos_cam: expected shape \(3,\)"):
        r.render(two, light_pos_cam=(1.0, 2.0))
    with pytest.raises(linktrack.Error, match="materials: expected 2"):
        r.render(two, materials=[linktrack.Material()])
    with pytest.raises(linktrack.Error, match="either albedo or materials"):
        r.render(two, np.ones((2, 3)), materials=[linktrack.Material()] * 2)
    with pytest.raises(linktrack.Error, match=r"materials\[1\].shininess"):
        r.render(two, materials=[linktrack.Material(), linktrack.Material(shininess=-1.0)])
    with pytest.raises(linktrack.Error, match="supersample: expected 1..8, got 9"):
        linktrack.Renderer(camera, [cube], device="cpu", supersample=9)
    with pytest.raises(linktrack.DeviceError, match="no-such-gpu"):
        linktrack.Renderer(camera, [cube], device="no-such-gpu")


def test_renderers_in_threads(camera, cube):
    """The GIL is released while rendering: renderers in threads run side by side."""
    poses = pose([0, 0, 1.0], 0.5, 0.5)[None]
    results, errors = {}, []

    def work(name, device):
        try:
            r = linktrack.Renderer(camera, [cube], device=device)
            results[name] = [r.render(poses)["label"] for _ in range(3)]
        except Exception as e:  # a thread's exception is lost unless kept: the test must see it
            errors.append((name, repr(e)))

    threads = [threading.Thread(target=work, args=(n, d)) for n, d in (("a", None), ("b", None), ("c", "cpu"))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not any(t.is_alive() for t in threads), "a rendering thread hung"
    assert errors == [] and set(results) == {"a", "b", "c"}, errors
    for labels in results.values():
        for lab in labels:
            np.testing.assert_array_equal(lab, results["c"][0])


def test_sample_arm_frame(sample_dir):
    seq = linktrack.Sequence.open(sample_dir)
    meshes = [link.mesh for link in seq.arm.links]
    gt, cams = seq.ground_truth, seq.camera_poses
    poses = np.stack([np.linalg.inv(cams[0]) @ gt[n][0] for n in seq.arm.link_names])
    r = linktrack.Renderer(seq.camera, meshes)
    out = r.render(poses, background=seq.image(0))
    assert out["image"].shape == (480, 640, 3)
    seen = np.unique(out["label"])
    assert len(seen) >= 4 and seen[0] == -1  # several links and some background
    dl = r.render_depth_labels(poses)
    np.testing.assert_array_equal(dl["label"], out["label"])
