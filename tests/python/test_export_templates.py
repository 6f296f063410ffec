"""linktrack export-templates: the linktrack-templates/1 file, read back with plain NumPy + json."""
from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

import linktrack
from linktrack import cli
from linktrack import templates_export as te


def run(argv: list[str], capsys) -> tuple[int, str, str]:
    rc = cli.main(["export-templates", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


def read_plain(path: str) -> tuple[dict, dict]:
    """The file as a user without linktrack reads it."""
    with np.load(path, allow_pickle=False) as f:
        header = json.loads(str(f["header"]))
        arrays = {k: f[k] for k in f.files if k != "header"}
    return header, arrays


def check_consistent(hdr: dict, a: dict, K: np.ndarray, inputs: dict[str, np.ndarray]) -> None:
    """Shapes, layout, the grid's centre and the reprojection of every point."""
    assert hdr["format"] == "linktrack-templates/1"
    A, B, N = hdr["grid"]["A"], hdr["grid"]["B"], hdr["grid"]["N"]
    L = len(hdr["links"])
    assert N == (2 * A + 1) * (2 * B + 1)
    assert a["poses"].shape == (L, N, 4, 4) and a["poses"].dtype == np.float64
    assert a["counts"].shape == (L, N) and a["counts"].dtype == np.int32
    assert a["offsets"].shape == (L, N) and a["offsets"].dtype == np.int64
    P = int(a["counts"].sum())
    assert hdr["totals"]["points"] == P and hdr["totals"]["templates"] == L * N
    for k, w in (("px", 2), ("dir", 2), ("model", 3)):
        assert a[k].shape == (P, w) and a[k].dtype == np.float32, k
    assert a["depth"].shape == (P,) and a["depth"].dtype == np.float32
    flat = a["counts"].ravel().astype(np.int64)
    np.testing.assert_array_equal(a["offsets"].ravel(), np.cumsum(flat) - flat)
    # The index rule and the (a, b) table.
    ab = np.array(hdr["grid"]["ab"])
    assert ab.shape == (N, 2)
    for h, (ga, gb) in enumerate(ab):
        assert h == (ga + A) * (2 * B + 1) + (gb + B)
    centre = (0 + A) * (2 * B + 1) + (0 + B)
    assert hdr["grid"]["centre_index"] == centre
    np.testing.assert_array_equal(np.abs(ab).max(0), [A, B])
    # The centre hypothesis is the input pose; every hypothesis keeps the pivot where it was.
    for l, name in enumerate(hdr["links"]):
        np.testing.assert_allclose(a["poses"][l, centre], inputs[name], rtol=0, atol=1e-12)
        piv = np.r_[hdr["grid"]["pivot_link"][l], 1.0]
        np.testing.assert_allclose(a["poses"][l] @ piv, np.broadcast_to(inputs[name] @ piv, (N, 4)), atol=1e-9)
    # Every pixel is where K projects its model point under its template's pose.
    which = np.repeat(np.arange(L * N), flat)
    T = a["poses"].reshape(-1, 4, 4)[which]
    p_cam = np.einsum("pij,pj->pi", T[:, :3, :3], a["model"].astype(float)) + T[:, :3, 3]
    uvw = p_cam @ K.T
    uv = uvw[:, :2] / uvw[:, 2:]
    err = np.abs(uv - a["px"]).max() if P else 0.0
    assert err < 1e-3, f"reprojection error {err:.2e} px"
    np.testing.assert_allclose(p_cam[:, 2], a["depth"], atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(a["dir"], axis=1), 1.0, atol=1e-5)


# --------------------------------------------------------------------------
# The sample sequence

def test_export_sample_sequence(sample_dir, tmp_path, capsys):
    out, sheet = tmp_path / "t.npz", tmp_path / "sheet.png"
    rc, stdout, err = run([str(out), "--sequence", sample_dir, "--frame", "3", "--A", "2", "--B", "3",
                           "--delta-deg", "2", "--sheet", str(sheet), "--quiet"], capsys)
    assert rc == 0, err
    assert "8 links x 35 viewpoints = 280 templates" in stdout and "ground truth of frame 3" in stdout
    hdr, a = read_plain(str(out))
    seq = linktrack.Sequence.open(sample_dir)
    T_cam_world = np.linalg.inv(seq.camera_poses[3])
    inputs = {n: T_cam_world @ P[3] for n, P in seq.ground_truth.items()}
    assert hdr["links"] == list(seq.arm.link_names)
    src = hdr["source"]
    assert (src["kind"], src["frame"], src["link_poses"]) == ("sequence", 3, "ground_truth")
    np.testing.assert_allclose(src["T_world_camera"], seq.camera_poses[3], atol=1e-12)
    assert hdr["camera"]["width"] == 640 and hdr["camera"]["height"] == 480
    check_consistent(hdr, a, np.asarray(seq.camera.K), inputs)
    centre = hdr["grid"]["centre_index"]
    assert (a["counts"][:, centre] > 100).all(), a["counts"][:, centre]
    # A contact sheet a person can look at: a real PNG with drawn strokes over most of a white page.
    import matplotlib.image as mpimg
    img = mpimg.imread(str(sheet))
    assert img.shape[0] > 800 and img.shape[1] > 800
    inked = (img[..., :3] < 0.8).any(-1).mean()
    assert 0.01 < inked < 0.5, inked


def test_load_templates_and_one_template(sample_dir, tmp_path, capsys):
    out = tmp_path / "t"  # no extension: written exactly as named
    rc, _, err = run([str(out), "--sequence", sample_dir, "--A", "1", "--B", "1", "--links", "link5,link2",
                      "--pivot", "proximal", "--quiet"], capsys)
    assert rc == 0, err
    assert out.is_file()
    d = te.load_templates(str(out))
    assert d["header"]["links"] == ["link2", "link5"]  # arm order
    seq = linktrack.Sequence.open(sample_dir)
    link5 = seq.arm.links[seq.arm.link_names.index("link5")]
    np.testing.assert_allclose(d["header"]["grid"]["pivot_link"][1], link5.proximal)
    t = te.template(d, "link5", 1, -1)
    h = te.grid_index(1, -1, 1, 1)
    assert len(t["px"]) == d["counts"][1, h]
    np.testing.assert_array_equal(t["T_cam_link"], d["poses"][1, h])
    # The same template straight from the engine.
    eng = linktrack.TemplateEngine(seq.arm, seq.camera, device="cpu")
    ref = eng.template(seq.arm.link_names.index("link5"), d["poses"][1, h])
    np.testing.assert_array_equal(t["px"], ref["px"])
    np.testing.assert_array_equal(t["depth"], ref["depth"])
    np.testing.assert_array_equal(t["model"], ref["model"])
    with pytest.raises(ValueError):
        te.template(d, "link5", 2, 0)


# --------------------------------------------------------------------------
# A tiny arm from files

def rot_x(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


@pytest.fixture
def tiny(tmp_path):
    arm_json = linktrack.make_snake_arm(str(tmp_path / "arm"), n_links=2, name="snake2")
    K = [[300.0, 0.0, 159.5], [0.0, 310.0, 119.5], [0.0, 0.0, 1.0]]
    cam = tmp_path / "camera.json"
    cam.write_text(json.dumps({"width": 320, "height": 240, "K": K, "dist": [0.05, -0.01, 0.0, 0.0, 0.0]}))
    poses = {}
    for i, name in enumerate(("link0", "link1")):
        T = np.eye(4)
        T[:3, :3] = rot_x(80.0 + 15 * i)  # the link axis across the view
        T[:3, 3] = [-0.05 + 0.1 * i, 0.01, 0.35]
        poses[name] = T
    cam_poses = tmp_path / "poses_cam.json"
    cam_poses.write_text(json.dumps({n: T.tolist() for n, T in poses.items()}))
    return {"arm": arm_json, "camera": str(cam), "poses": str(cam_poses), "T_cam_link": poses,
            "K": np.array(K), "dir": tmp_path}


def test_export_tiny_arm_from_files(tiny, capsys):
    out, sheet = tiny["dir"] / "out" / "tiny.npz", tiny["dir"] / "tiny.png"
    rc, stdout, err = run([str(out), "--arm", tiny["arm"], "--camera", tiny["camera"], "--poses", tiny["poses"],
                           "--A", "3", "--B", "1", "--spacing-px", "2.5", "--crease-deg", "40",
                           "--sheet", str(sheet), "--quiet"], capsys)
    assert rc == 0, err
    assert "2 links x 21 viewpoints = 42 templates" in stdout and "MB" in stdout
    hdr, a = read_plain(str(out))
    assert hdr["links"] == ["link0", "link1"]
    assert hdr["templates"]["spacing_px"] == 2.5 and hdr["templates"]["crease_deg"] == 40.0
    assert hdr["camera"]["dist"][0] == 0.05  # recorded, not applied: px obey K alone
    assert hdr["source"]["kind"] == "files" and hdr["source"]["poses_are"] == "T_cam_link"
    check_consistent(hdr, a, tiny["K"], tiny["T_cam_link"])
    assert (a["counts"] > 50).all()
    assert sheet.stat().st_size > 10_000


def test_world_poses_with_camera_pose_match(tiny, capsys):
    """T_world_link + T_world_camera (as a TUM line) give the same templates as T_cam_link."""
    T_wc = np.eye(4)
    T_wc[:3, :3] = rot_x(30.0)
    T_wc[:3, 3] = [0.1, -0.2, 0.3]
    world = tiny["dir"] / "poses_world.json"
    world.write_text(json.dumps({n: (T_wc @ T).tolist() for n, T in tiny["T_cam_link"].items()}))
    half = math.radians(15.0)
    tum = f"1.5 0.1 -0.2 0.3 {math.sin(half)} 0 0 {math.cos(half)}"
    ref, out = tiny["dir"] / "ref.npz", tiny["dir"] / "world.npz"
    base = ["--arm", tiny["arm"], "--camera", tiny["camera"], "--A", "1", "--B", "1", "--quiet"]
    assert run([str(ref), *base, "--poses", tiny["poses"]], capsys)[0] == 0
    rc, stdout, err = run([str(out), *base, "--poses", str(world), "--world", "--camera-pose", tum], capsys)
    assert rc == 0, err
    assert "T_world_link" in stdout
    _, r = read_plain(str(ref))
    hdr, w = read_plain(str(out))
    np.testing.assert_allclose(w["poses"], r["poses"], atol=1e-12)
    np.testing.assert_allclose(hdr["source"]["T_world_camera"], T_wc, atol=1e-12)
    np.testing.assert_array_equal(w["counts"], r["counts"])
    np.testing.assert_allclose(w["px"], r["px"], atol=1e-3)
    # The same camera pose as a 4x4 JSON file.
    cam_json = tiny["dir"] / "T_world_camera.json"
    cam_json.write_text(json.dumps(T_wc.tolist()))
    np.testing.assert_allclose(te.read_camera_pose(str(cam_json)), T_wc, atol=1e-12)


def test_links_subset_matches_full_export(tiny, capsys):
    full, part = tiny["dir"] / "full.npz", tiny["dir"] / "part.npz"
    base = ["--arm", tiny["arm"], "--camera", tiny["camera"], "--poses", tiny["poses"], "--A", "1", "--B", "2",
            "--quiet"]
    assert run([str(full), *base], capsys)[0] == 0
    assert run([str(part), *base, "--links", "link1"], capsys)[0] == 0
    hf, f = read_plain(str(full))
    hp, p = read_plain(str(part))
    assert hp["links"] == ["link1"]
    np.testing.assert_array_equal(p["counts"][0], f["counts"][1])
    s = slice(int(f["offsets"][1, 0]), None)
    for k in ("px", "dir", "model", "depth"):
        np.testing.assert_array_equal(p[k], f[k][s])


def test_pose_from_tum_matches_a_rotation():
    half = math.radians(40.0) / 2
    T = te.pose_from_tum([0.0, 1, 2, 3, math.sin(half), 0, 0, math.cos(half)], "t")
    np.testing.assert_allclose(T[:3, :3], rot_x(40.0), atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [1, 2, 3])


# --------------------------------------------------------------------------
# Bad input: exit status 2 and one line, no traceback

def assert_one_line_error(rc: int, err: str, *words: str) -> None:
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("linktrack export-templates: ")
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], lines[0]


def test_missing_sequence(tmp_path, capsys):
    rc, _, err = run([str(tmp_path / "o.npz"), "--sequence", str(tmp_path / "nope")], capsys)
    assert_one_line_error(rc, err, "nope")
    assert not (tmp_path / "o.npz").exists()


def test_unknown_link_and_frame_out_of_range(sample_dir, tmp_path, capsys):
    rc, _, err = run([str(tmp_path / "o.npz"), "--sequence", sample_dir, "--links", "link3,elbow"], capsys)
    assert_one_line_error(rc, err, "'elbow'", "link0")
    rc, _, err = run([str(tmp_path / "o.npz"), "--sequence", sample_dir, "--frame", "60"], capsys)
    assert_one_line_error(rc, err, "frame 60", "0..59")
    assert not (tmp_path / "o.npz").exists()


def test_bad_file_inputs(tiny, capsys):
    out = str(tiny["dir"] / "o.npz")
    base = ["--arm", tiny["arm"], "--camera", tiny["camera"]]
    rc, _, err = run([out, *base, "--links", "link9", "--poses", tiny["poses"]], capsys)
    assert_one_line_error(rc, err, "'link9'")
    bad = tiny["dir"] / "bad.json"
    bad.write_text(json.dumps({"link0": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}))
    rc, _, err = run([out, *base, "--poses", str(bad)], capsys)
    assert_one_line_error(rc, err, "bad.json", "4x4")
    rc, _, err = run([out, *base, "--poses", tiny["poses"], "--world"], capsys)
    assert_one_line_error(rc, err, "--camera-pose")
    rc, _, err = run([out, *base, "--poses", str(tiny["dir"] / "absent.json")], capsys)
    assert_one_line_error(rc, err, "absent.json")
    rc, _, err = run([out], capsys)
    assert_one_line_error(rc, err, "--sequence")
    with pytest.raises(SystemExit) as e:  # argparse: a negative grid size
        cli.main(["export-templates", out, *base, "--poses", tiny["poses"], "--A", "-1"])
    assert e.value.code == 2
    assert not os.path.exists(out)


def test_sequence_without_ground_truth_uses_initial_poses(sample_dir, tmp_path, capsys):
    seq_dir = tmp_path / "seq"
    seq_dir.mkdir()
    meta = json.loads(open(os.path.join(sample_dir, "sequence.json")).read())
    del meta["ground_truth"]
    for k in ("arm", "image_dir", "camera_poses", "initial_link_poses"):
        first = meta[k].split("/")[0]
        if not (seq_dir / first).exists():
            os.symlink(os.path.join(sample_dir, first), seq_dir / first)
    (seq_dir / "sequence.json").write_text(json.dumps(meta))
    out = tmp_path / "o.npz"
    rc, stdout, err = run([str(out), "--sequence", str(seq_dir), "--A", "0", "--B", "0", "--quiet"], capsys)
    assert rc == 0, err
    assert "initial poses of frame 0" in stdout
    hdr, a = read_plain(str(out))
    seq = linktrack.Sequence.open(str(seq_dir))
    assert hdr["source"]["link_poses"] == "initial_poses" and hdr["grid"]["N"] == 1
    T_cam_world = np.linalg.inv(seq.camera_poses[0])
    check_consistent(hdr, a, np.asarray(seq.camera.K), {n: T_cam_world @ T for n, T in seq.initial_poses.items()})
    rc, _, err = run([str(out), "--sequence", str(seq_dir), "--frame", "1"], capsys)
    assert_one_line_error(rc, err, "no ground truth", "frame 0")
