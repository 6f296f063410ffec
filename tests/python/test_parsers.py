"""Hostile and malformed inputs for every parser (issue 23).

Inputs that once crashed the interpreter run in a fresh interpreter each, so
that a crash fails one test instead of ending pytest; they must end in
linktrack.Error or FileNotFoundError naming the file (or load, when valid). Inputs that were once
taken silently run in-process. Big and deep inputs are generated here.
"""
from __future__ import annotations

import base64
import json
import os
import struct
import subprocess
import sys
import time

import numpy as np
import pytest

import linktrack
from conftest import binary_stl, cube_corners

DEEP = 100_000

# --- file builders -----------------------------------------------------------


def triangle_buffer() -> bytes:
    return struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)


def gltf(nodes=None, scenes=None, scene=0, accessor=None, extras=None) -> dict:
    data = triangle_buffer()
    acc = {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}
    acc.update(accessor or {})
    acc = {k: v for k, v in acc.items() if v is not None}
    g = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": len(data),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode()}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(data)}],
        "accessors": [acc],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "nodes": nodes if nodes is not None else [{"mesh": 0}],
        "scenes": scenes if scenes is not None else [{"nodes": [0]}],
    }
    if scene is not None:
        g["scene"] = scene
    if extras is not None:
        g["extras"] = extras
    return g


def gltf_text(g: dict, extras_raw: str | None = None) -> str:
    text = json.dumps(g)
    if extras_raw is not None:  # deep nesting json.dumps cannot write
        text = text[:-1] + ', "extras": ' + extras_raw + "}"
    return text


def glb(json_text: str) -> bytes:
    j = json_text.encode()
    j += b" " * (-len(j) % 4)
    body = struct.pack("<II", len(j), 0x4E4F534A) + j
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


def deep_list(n: int = DEEP) -> str:
    return "[" * n + "]" * n


def calibration_yaml(camera_matrix: str, width: str = "640", extra: str = "") -> str:
    return ("%YAML:1.0\n---\nimage_width: " + width + "\nimage_height: 480\n"
            "camera_matrix: " + camera_matrix + "\n" + extra)


GOOD_K = "!!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 500., 0., 320., 0., 500., 240., 0., 0., 1. ]"


def ros_yaml(rows: int, cols: int, data: list) -> str:
    return ("image_width: 640\nimage_height: 480\ncamera_name: cam\n"
            f"camera_matrix:\n  rows: {rows}\n  cols: {cols}\n  data: {data}\n"
            "distortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n")


def xml_calibration(body: str) -> str:
    return '<?xml version="1.0"?>\n<opencv_storage>\n' + body + "</opencv_storage>\n"


# --- crash inputs: each in its own interpreter ----------------------------------

CALL = {
    "mesh": "linktrack.Mesh.load(path)",
    "camera": "linktrack.Camera.from_file(path)",
    "arm": "linktrack.Arm.from_json(path)",
    "sequence": "linktrack.Sequence.open(path)",
    "tum": "linktrack.read_tum(path, 30.0)",
    "config": "linktrack.check_tracker_config(path)",
}

CHILD = """
import sys, linktrack
path = sys.argv[1]
try:
    {call}
except (linktrack.Error, FileNotFoundError, OSError) as e:
    print("RAISED", type(e).__name__, e)
else:
    print("ACCEPTED")
"""


def crash_cases() -> list:
    tri = gltf()
    cases = [
        # glTF / GLB node graphs, scenes and indices
        ("self_child.gltf", gltf_text(gltf(nodes=[{"mesh": 0, "children": [0]}])), "mesh", "reached twice"),
        ("loop.gltf", gltf_text(gltf(nodes=[{"mesh": 0, "children": [1]}, {"children": [0]}])), "mesh",
         "reached twice"),
        ("loop_no_scene.gltf", gltf_text(gltf(nodes=[{"mesh": 0, "children": [1]}, {"children": [0]}],
                                              scenes=[], scene=None)), "mesh", "cycle"),
        ("two_parents.gltf", gltf_text(gltf(nodes=[{"children": [2]}, {"children": [2]}, {"mesh": 0}],
                                            scenes=[{"nodes": [0, 1]}])), "mesh", "reached twice"),
        ("self_child.glb", glb(gltf_text(gltf(nodes=[{"mesh": 0, "children": [0]}]))), "mesh", "reached twice"),
        ("scene_big.gltf", gltf_text(gltf(scene=2147483647)), "mesh", "scene"),
        ("scene_1e8.gltf", gltf_text(gltf(scene=100000000)), "mesh", "scene"),
        ("scene_5.gltf", gltf_text(gltf(scene=5)), "mesh", "scene"),
        ("extras_deep.gltf", gltf_text(tri, extras_raw=deep_list()), "mesh", "nested deeper"),
        ("extras_deep.glb", glb(gltf_text(tri, extras_raw=deep_list())), "mesh", "nested deeper"),
        ("extras_deep_map.gltf", gltf_text(tri, extras_raw='{"a":' * DEEP + "1" + "}" * DEEP), "mesh",
         "nested deeper"),
        ("no_buffer_view.gltf", gltf_text(gltf(accessor={"bufferView": None})), "mesh", "bufferView"),
        ("missing_node.gltf", gltf_text(gltf(scenes=[{"nodes": [9]}])), "mesh", "node 9 does not exist"),
        ("missing_child.gltf", gltf_text(gltf(nodes=[{"mesh": 0, "children": [5]}])), "mesh",
         "node 5 does not exist"),
        ("missing_mesh.gltf", gltf_text(gltf(nodes=[{"mesh": 7}])), "mesh", "mesh 7 does not exist"),
        ("count_2_62.gltf", gltf_text(gltf(accessor={"count": 2**62})), "mesh", "run past"),
        ("count_2_64m1.gltf", gltf_text(gltf(accessor={"count": 2**64 - 1})), "mesh", ""),
        ("offset_huge.gltf", gltf_text(gltf(accessor={"byteOffset": 2**63})), "mesh", ""),
        ("glb_truncated.glb", glb(gltf_text(tri))[:30], "mesh", "GLB"),
        # valid, but a recursive walk of its 20,000-node chain overflows the stack
        ("chain.gltf", gltf_text(gltf(nodes=[{"children": [i + 1]} for i in range(19_999)] + [{"mesh": 0}])),
         "mesh", None),
        # JSON nesting where a number or a string is expected
        ("camera_deep.json", '{"width": ' + deep_list() + ', "height": 480}', "camera", "nested deeper"),
        ("arm_deep.json", '{"format": "linkarm/1", "name": ' + deep_list() + "}", "arm", "nested deeper"),
        ("sequence.json", '{"format": ' + deep_list() + "}", "sequence", "nested deeper"),
        ("config_deep.json", '{"engine": {"orientation_deg": ' + deep_list() + "}}", "config", "nested deeper"),
        ("camera_deep_map.json", '{"width": ' + '{"a":' * DEEP + "1" + "}" * DEEP + "}", "camera",
         "nested deeper"),
        # OpenCV YAML / ROS camera_info YAML / OpenCV XML
        ("flow_list.yaml", calibration_yaml(deep_list()), "camera", "nested deeper"),
        ("flow_map.yaml", calibration_yaml("{a: " * DEEP + "1" + "}" * DEEP), "camera", "nested deeper"),
        ("ros_flow.yaml", ros_yaml(3, 3, [0] * 9).replace("data: [0, 0, 0, 0, 0]", "data: " + deep_list()),
         "camera", "nested deeper"),
        ("dashes.yaml", "image_width: " + "-" * 65536 + "\n", "camera", ""),
        ("dashes_spaced.yaml", "image_width: " + "- " * 65536 + "\n", "camera", ""),
        ("dashes_lines.yaml", "image_width:\n" + "-" * 65536 + "\n", "camera", ""),
        ("deep.xml", xml_calibration("<a>" * DEEP + "1" + "</a>" * DEEP), "camera", "nested deeper"),
        ("seventeen.xml", '<?xml n=""?><e d=', "camera", ""),
        ("unclosed_attr.xml", '<?xml version="1.0"?>\n<opencv_storage><a type_id="x', "camera", ""),
        ("unclosed_tag.xml", '<?xml version="1.0"?>\n<opencv_storage><a', "camera", ""),
        ("unclosed_comment.xml", '<?xml version="1.0"?>\n<opencv_storage><!-- ', "camera", ""),
        # messages that quote bytes which are not UTF-8
        ("latin1.stl", b"solid x\nfacet normal 0 0 1\n\xff\xfe\xe9t\n", "mesh", "\\xFF"),
        ("latin1.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 \xe93\n", "mesh", "\\xE9"),
        ("latin1.txt", b"0.0 1 2 \xff 0 0 0 1\n", "tum", "\\xFF"),
    ]
    return cases


@pytest.mark.parametrize("name,content,api,expect", crash_cases(), ids=[c[0] for c in crash_cases()])
def test_crash_input_raises(tmp_path, name, content, api, expect):
    path = tmp_path / name
    if name == "sequence.json":
        path = tmp_path / "seq" / name
        path.parent.mkdir()
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-c", CHILD.format(call=CALL[api]), str(path)],
                       capture_output=True, text=True, timeout=120)
    elapsed = time.monotonic() - t0
    assert r.returncode == 0, f"exit {r.returncode} (a signal is negative)\n{r.stdout}\n{r.stderr[-2000:]}"
    if expect is None:  # a valid input
        assert r.stdout.startswith("ACCEPTED"), r.stdout
        return
    assert r.stdout.startswith("RAISED"), r.stdout + r.stderr[-2000:]
    assert name in r.stdout, f"the message does not name the file: {r.stdout}"
    assert expect in r.stdout, r.stdout
    assert elapsed < 60


# --- silently accepted inputs: now errors ----------------------------------------


def write(tmp_path, name: str, text: str | bytes) -> str:
    p = tmp_path / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    return str(p)


@pytest.mark.parametrize("entry", ['"x"', "null", "[1, 2]", "{a: 1}", "x"])
def test_yaml_matrix_entry_must_be_a_number(tmp_path, entry):
    k = GOOD_K.replace("0., 500.", entry + ", 500.")
    with pytest.raises(linktrack.Error, match=r"camera_matrix.data\[3\]: expected a number"):
        linktrack.Camera.from_file(write(tmp_path, "k.yaml", calibration_yaml(k)))


def test_yaml_good_calibrations_still_load(tmp_path):
    cam = linktrack.Camera.from_file(write(tmp_path, "k.yaml", calibration_yaml(
        GOOD_K, extra="distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
                      "   data: [ -0.1, 0.01, 0., 0., 0. ]\n")))
    assert (cam.width, cam.height, cam.K[0, 0]) == (640, 480, 500.0)
    ros = linktrack.Camera.from_file(write(tmp_path, "ros.yaml", ros_yaml(3, 3, [500, 0, 320, 0, 500, 240, 0, 0, 1])))
    assert ros.K[0, 2] == 320.0
    xml = linktrack.Camera.from_file(write(tmp_path, "k.xml", xml_calibration(
        "<image_width>640</image_width><image_height>480</image_height>"
        '<camera_matrix type_id="opencv-matrix"><rows>3</rows><cols>3</cols><dt>d</dt>'
        "<data>500. 0. 320. 0. 500. 240. 0. 0. 1.</data></camera_matrix>")))
    assert xml.K[1, 1] == 500.0


def test_ros_matrix_shape_must_match_its_declaration(tmp_path):
    with pytest.raises(linktrack.Error, match=r"camera_matrix: declared 7x1 but data holds 9 numbers"):
        linktrack.Camera.from_file(write(tmp_path, "r.yaml", ros_yaml(7, 1, [500, 0, 320, 0, 500, 240, 0, 0, 1])))


def test_matrix_values_must_fit_dt(tmp_path):
    k = GOOD_K.replace("dt: d", "dt: u").replace("320.", "280.7")
    with pytest.raises(linktrack.Error, match=r"camera_matrix.data\[0\]: 500.* does not fit dt 'u'"):
        linktrack.Camera.from_file(write(tmp_path, "u.yaml", calibration_yaml(k)))


@pytest.mark.parametrize("width,match", [("640.7", "expected an integer"), ("2e9", "outside"), ("0", "outside"),
                                         ('"640"', "expected a number")])
def test_camera_size_integer_and_range(tmp_path, width, match):
    with pytest.raises(linktrack.Error, match="w.yaml: image_width: .*" + match):
        linktrack.Camera.from_file(write(tmp_path, "w.yaml", calibration_yaml(GOOD_K, width=width)))
    cam = {"width": json.loads(width) if width != "2e9" else 2e9, "height": 480,
           "K": [[500, 0, 320], [0, 500, 240], [0, 0, 1]]}
    if width == "2e9":
        cam["height"] = 2e9
    with pytest.raises(linktrack.Error, match=r"c.json: width: "):
        linktrack.Camera.from_file(write(tmp_path, "c.json", json.dumps(cam)))


def test_camera_json_integral_float_size_is_fine(tmp_path):
    cam = {"width": 640.0, "height": 480, "K": [[500, 0, 320], [0, 500, 240], [0, 0, 1]]}
    assert linktrack.Camera.from_file(write(tmp_path, "c.json", json.dumps(cam))).width == 640


@pytest.mark.parametrize("rotation,match", [([0, 0, 0, 0], "length 0"), ([0, 0, 0, 2], "length 2"),
                                            ([0, 0, 0, 1.01], "length 1.01")])
def test_gltf_rotation_must_be_unit(tmp_path, rotation, match):
    p = write(tmp_path, "r.gltf", gltf_text(gltf(nodes=[{"mesh": 0, "rotation": rotation}])))
    with pytest.raises(linktrack.Error, match=r"r.gltf: glTF node 0: rotation quaternion has " + match):
        linktrack.Mesh.load(p)


def test_gltf_shear_matrix_is_an_error(tmp_path):
    shear = [1, 0, 0, 0, 0.5, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
    with pytest.raises(linktrack.Error, match=r"s.gltf: glTF node 0: matrix shears"):
        linktrack.Mesh.load(write(tmp_path, "s.gltf", gltf_text(gltf(nodes=[{"mesh": 0, "matrix": shear}]))))
    # rotation about z by 90 degrees, non-uniform scale and a translation: fine
    rs = [0, 2, 0, 0, -3, 0, 0, 0, 0, 0, 1, 0, 5, 6, 7, 1]
    m = linktrack.Mesh.load(write(tmp_path, "ok.gltf", gltf_text(gltf(nodes=[{"mesh": 0, "matrix": rs}]))))
    assert np.allclose(sorted(m.vertices[:, 0]), [2, 5, 5])


@pytest.mark.parametrize("line,match", [("1e300 0 0 0 0 0 0 1", "timestamp 1e300 is past frame"),
                                        ("0 0 0 0 1e200 1e200 1e200 1e200", r"quaternion \(qx qy qz qw\) has length 2e\+200"),
                                        ("0 0 0 0 0 0 0 2", r"quaternion \(qx qy qz qw\) has length 2, expected 1 within 0.001"),
                                        ("0 0 0 0 0 0 0 0", r"quaternion \(qx qy qz qw\) has length 0,")])
def test_tum_range_and_unit_quaternion(tmp_path, line, match):
    with pytest.raises(linktrack.Error, match=r"t.txt: line 1: " + match):
        linktrack.read_tum(write(tmp_path, "t.txt", line + "\n"), 30.0)


def test_tum_nearly_unit_quaternion_is_fine(tmp_path):
    poses = linktrack.read_tum(write(tmp_path, "t.txt", "0.5 1 2 3 0 0 0.7071 0.7071\n"), 30.0)
    assert list(poses) == [15]


def test_arm_link_of_infinite_length(tmp_path):
    (tmp_path / "m.stl").write_bytes(binary_stl(cube_corners(0.1)))
    arm = {"format": "linkarm/1", "links": [{"name": "a", "mesh": "m.stl", "proximal": [-1e308, 0, 0],
                                             "distal": [1e308, 0, 0]}], "base": {"link": "a", "world": [0, 0, 0]}}
    with pytest.raises(linktrack.Error, match=r"links\[0\]: proximal and distal are too far apart"):
        linktrack.Arm.from_json(write(tmp_path, "arm.json", json.dumps(arm)))


OBJ_HEAD = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvt 0 0\n"


@pytest.mark.parametrize("line,match", [("f 1.9 2.5 3.99", "face index '1.9'"), ("f 1abc 2xyz 3", "face index '1abc'"),
                                        ("v 0 0 0abc", "vertex coordinate '0abc'"), ("f 1/ 2 3", "face index '1/'"),
                                        ("f 1/2/x 2 3", "face index '1/2/x'"), ("f 99999999999999999 2 3", "face index"),
                                        ("v 1e999 0 0", "vertex coordinate '1e999'")])
def test_obj_strict_numbers(tmp_path, line, match):
    with pytest.raises(linktrack.Error, match=r"o.obj: line 6: " + match):
        linktrack.Mesh.load(write(tmp_path, "o.obj", OBJ_HEAD + line + "\n"))


@pytest.mark.parametrize("face", ["f 1 2 3", "f 1/1/1 2/1/1 3/1/1", "f 1//1 2//1 3//1", "f 1/1 2/1 3/1", "f -3 -2 -1"])
def test_obj_valid_faces(tmp_path, face):
    m = linktrack.Mesh.load(write(tmp_path, "o.obj", OBJ_HEAD + face + "\n"))
    assert len(m.triangles) == 1


def test_sequence_frames_must_be_an_integer_in_range(tmp_path):
    for frames, match in [(2.5, "expected an integer"), (1e300, "outside")]:
        d = tmp_path / f"s{frames}"
        d.mkdir()
        (d / "sequence.json").write_text(json.dumps({"format": "linkseq/1", "arm": "arm.json", "frames": frames}))
        with pytest.raises((linktrack.Error, FileNotFoundError)):
            linktrack.Sequence.open(str(d))


def test_device_files_are_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="not a regular file"):
        linktrack.Mesh.load("/dev/zero")
    with pytest.raises(FileNotFoundError, match="not a regular file"):
        linktrack.read_tum(str(tmp_path), 30.0)


# --- mesh loading time and simplification ------------------------------------------


def random_stl(n: int, rng) -> bytes:
    corners = rng.random((3 * n, 3)).astype(np.float32)
    rec = np.zeros(n, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = corners.reshape(n, 3, 3)
    return bytes(80) + struct.pack("<I", n) + rec.tobytes()


def test_random_60k_triangle_stl_loads_fast(tmp_path, rng):
    p = write(tmp_path, "r.stl", random_stl(60_000, rng))
    t0 = time.monotonic()
    m = linktrack.Mesh.load(p, face_budget=0)
    elapsed = time.monotonic() - t0
    assert len(m.triangles) == 60_000
    assert elapsed < 3.0, f"{elapsed:.2f} s"


def fan_stl(n: int) -> bytes:
    """A disc of n triangles around one vertex (a vertex of degree n)."""
    a = np.linspace(0, 2 * np.pi, n + 1)
    rim = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], 1)
    corners = np.zeros((n, 3, 3), np.float32)
    corners[:, 1] = rim[:-1]
    corners[:, 2] = rim[1:]
    rec = np.zeros(n, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = corners
    return bytes(80) + struct.pack("<I", n) + rec.tobytes()


def test_fan_apex_of_high_degree_loads_fast(tmp_path):
    t0 = time.monotonic()
    m = linktrack.Mesh.load(write(tmp_path, "fan.stl", fan_stl(100_000)), face_budget=0)
    assert time.monotonic() - t0 < 3.0
    assert len(m.segment_table()["endpoints"]) == 200_000
    assert m.diameter == pytest.approx(2.0, rel=1e-6)


def test_diameter_against_all_pairs(tmp_path, rng):
    for k in range(5):
        pts = rng.normal(size=(300, 3)) * rng.uniform(0.1, 3, size=3)
        corners = pts[rng.integers(0, len(pts), size=(600, 3))].reshape(-1, 3)
        m = linktrack.Mesh.load(write(tmp_path, f"d{k}.stl", binary_stl(corners)), weld_tolerance=0)
        v = m.vertices.astype(float)
        exact = np.sqrt(((v[:, None] - v[None]) ** 2).sum(-1).max())
        assert exact * 0.968 <= m.diameter <= exact * (1 + 1e-6)


def sphere_stl(subdivisions: int) -> bytes:
    """An icosphere of radius 0.05 m: 20 * 4^subdivisions triangles."""
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
         (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11),
         (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    tris = np.array([[v[i] for i in face] for face in f], float)
    for _ in range(subdivisions):
        a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
        ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
        tris = np.concatenate([np.stack(x, 1) for x in [(a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)]])
    tris = 0.05 * tris / np.linalg.norm(tris, axis=2, keepdims=True)
    n = len(tris)
    rec = np.zeros(n, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = tris.astype(np.float32)
    return bytes(80) + struct.pack("<I", n) + rec.tobytes()


def test_simplification_above_the_face_budget(tmp_path):
    p = write(tmp_path, "s.stl", sphere_stl(5))  # 20480 triangles
    full = linktrack.Mesh.load(p)
    assert not full.simplified and full.simplification_error_m == 0 and len(full.triangles) == 20480
    small = linktrack.Mesh.load(p, face_budget=2000, max_simplification_error_m=1e-3)
    assert small.simplified and small.source_triangles == 20480
    assert len(small.triangles) <= 2000
    assert 0 < small.simplification_error_m <= 1e-3
    # every kept vertex still lies within the error of the sphere
    r = np.linalg.norm(small.vertices[np.unique(small.triangles)], axis=1)
    assert np.abs(r - 0.05).max() <= 1e-3
    # a tight error bound keeps more faces than the budget asks
    tight = linktrack.Mesh.load(p, face_budget=2000, max_simplification_error_m=1e-6)
    assert len(tight.triangles) > 2000 and tight.simplification_error_m <= 1e-6
    with pytest.raises(linktrack.Error, match="max_simplification_error_m"):
        linktrack.Mesh.load(p, face_budget=2000, max_simplification_error_m=-1.0)
