"""Offline template export (method steps 6-10): ``linktrack export-templates``.

For every link of an arm at one predicted pose, the viewpoint grid (step 6)
gives N = (2A+1)(2B+1) pose hypotheses ``T_cam_link``; the template engine's
C++ reference samples each hypothesis's visible contours into a point set
(steps 7-10). This module writes all of them to one ``.npz`` file that plain
NumPy reads, and draws a contact sheet a person can check at a glance.

File format ``linktrack-templates/1`` (full description: docs/templates-format.md)
-------------------------------------------------------------------------------
One ``np.savez_compressed`` archive; every array is plain (no pickles)::

    header   0-d unicode array, a JSON document: json.loads(str(f["header"]))
    poses    float64 (n_links, N, 4, 4)  hypothesis T_cam_link: p_cam = R p_link + t
    counts   int32   (n_links, N)        points in each template
    offsets  int64   (n_links, N)        first point of each template in the flat arrays
    px       float32 (P, 2)  pixel (u, v); (0, 0) is the centre of the top-left pixel
    dir      float32 (P, 2)  unit direction of the contour in the image
    model    float32 (P, 3)  link-frame point (metres) that projects to px
    depth    float32 (P,)    camera-frame z of that point (metres)

Template (l, h) is rows ``offsets[l, h] : offsets[l, h] + counts[l, h]`` of
px/dir/model/depth; hypothesis h of grid cell (a, b) is
``h = (a + A) * (2B + 1) + (b + B)``, and h at (0, 0) is the input pose itself.
``header["links"][l]`` names link l. Pixels follow the ideal pinhole model
(K only): with a distorted camera they are coordinates in the undistorted
image. A template may be empty (the link behind the camera) and may hold
points outside the image (the scorer drops those).

Reading it without linktrack::

    import json, numpy as np
    f = np.load("templates.npz")
    hdr = json.loads(str(f["header"]))
    A, B = hdr["grid"]["A"], hdr["grid"]["B"]
    l, h = hdr["links"].index("link3"), (a + A) * (2 * B + 1) + (b + B)
    rows = slice(f["offsets"][l, h], f["offsets"][l, h] + f["counts"][l, h])
    px, T_cam_link = f["px"][rows], f["poses"][l, h]

Python API: :func:`make_templates` (arrays and header in memory),
:func:`save_templates`, :func:`load_templates`, :func:`template` (one
template's points), :func:`contact_sheet`.
"""
from __future__ import annotations

import json
import math
import os
from typing import Iterable, Mapping

import numpy as np

from . import _core
from .viewgrid import grid_ab, grid_index, grid_size

FORMAT = "linktrack-templates/1"
ARRAYS = ("poses", "counts", "offsets", "px", "dir", "model", "depth")
PIVOTS = ("centre", "proximal")
INDEX_RULE = "(a+A)*(2B+1)+(b+B)"


# --------------------------------------------------------------------------
# The viewpoint grid

def link_pivot(link: "_core.Link", pivot: str) -> np.ndarray:
    """The grid's pivot in the link frame: the mesh's bounding-box centre or the proximal joint."""
    if pivot == "centre":
        return np.asarray(link.mesh.centre, float)
    if pivot == "proximal":
        return np.asarray(link.proximal, float)
    raise ValueError(f"pivot must be one of {', '.join(PIVOTS)}, got {pivot!r}")


# --------------------------------------------------------------------------
# Poses from files

def check_pose(T, what: str) -> np.ndarray:
    """A (4, 4) float64 rigid transform, or ValueError naming `what`."""
    try:
        M = np.asarray(T, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected a 4x4 matrix (a list of 4 rows of 4 numbers)") from None
    if M.shape != (4, 4):
        raise ValueError(f"{what}: expected a 4x4 matrix (a list of 4 rows of 4 numbers), got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError(f"{what}: the matrix holds non-finite numbers")
    if np.abs(M[3] - [0, 0, 0, 1]).max() > 1e-9:
        raise ValueError(f"{what}: the last row must be 0 0 0 1, got {M[3].tolist()}")
    R = M[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-5 or np.linalg.det(R) < 0:
        raise ValueError(f"{what}: the upper-left 3x3 block is not a rotation")
    return M


def _read_json(path: str, what: str):
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: {what} not found")
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON ({e.msg}, line {e.lineno})") from None


def read_link_poses(path: str) -> dict[str, np.ndarray]:
    """A JSON object link name -> 4x4 pose (the frames are the caller's to say)."""
    data = _read_json(path, "poses file")
    if not isinstance(data, dict) or not data:
        raise ValueError(f"{path}: expected a JSON object link name -> 4x4 pose")
    return {str(k): check_pose(v, f"{path}: {k}") for k, v in data.items()}


def pose_from_tum(values: Iterable[float], what: str) -> np.ndarray:
    """``tx ty tz qx qy qz qw`` (7 numbers) or with a leading timestamp (8) -> 4x4."""
    try:
        v = [float(x) for x in values]
    except ValueError:
        v = []
    if len(v) == 8:
        v = v[1:]
    if len(v) != 7 or not all(math.isfinite(x) for x in v):
        raise ValueError(f"{what}: a TUM pose is 'timestamp tx ty tz qx qy qz qw' (or without the timestamp)")
    t, (x, y, z, w) = v[:3], v[3:]
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n < 1e-9:
        raise ValueError(f"{what}: the quaternion is zero")
    x, y, z, w = x / n, y / n, z / n, w / n
    T = np.eye(4)
    T[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    T[:3, 3] = t
    return T


def read_camera_pose(spec: str) -> np.ndarray:
    """T_world_camera from a 4x4 JSON file, a file holding one TUM line, or a TUM line itself."""
    if os.path.isfile(spec):
        if spec.lower().endswith(".json"):
            return check_pose(_read_json(spec, "camera pose"), spec)
        with open(spec, encoding="utf-8") as fh:
            lines = [ln.split("#", 1)[0].split() for ln in fh]
        lines = [ln for ln in lines if ln]
        if len(lines) != 1:
            raise ValueError(f"{spec}: expected exactly one TUM pose line, found {len(lines)}")
        return pose_from_tum(lines[0], spec)
    parts = spec.replace(",", " ").split()
    if len(parts) in (7, 8):
        try:
            return pose_from_tum(parts, "--camera-pose")
        except ValueError:
            pass
    raise FileNotFoundError(f"{spec}: camera pose file not found (nor a TUM line 'tx ty tz qx qy qz qw')")


# --------------------------------------------------------------------------
# Making, writing and reading templates

def select_links(arm: "_core.Arm", names: Iterable[str] | None) -> list[int]:
    """Indices (arm order) of the named links, every link for None; ValueError for an unknown name."""
    all_names = list(arm.link_names)
    if names is None:
        return list(range(len(all_names)))
    wanted = [n.strip() for n in names if n.strip()]
    if not wanted:
        raise ValueError("--links: no link named")
    for n in wanted:
        if n not in all_names:
            raise ValueError(f"link {n!r} is not in the arm (its links: {', '.join(all_names)})")
    return [i for i, n in enumerate(all_names) if n in wanted]


def make_templates(arm: "_core.Arm", camera: "_core.Camera", T_cam_link: Mapping[str, np.ndarray], *,
                   A: int = 7, B: int = 7, delta_deg: float = 1.0, pivot: str = "centre",
                   spacing_px: float = 3.0, crease_deg: float = 35.0, near_m: float = 0.01,
                   links: Iterable[str] | None = None, source: dict | None = None,
                   progress: bool = False) -> dict:
    """Every selected link's templates on the viewpoint grid around its pose.

    T_cam_link: link name -> (4, 4) predicted pose (the grid's centre) for at
    least the selected links. links: names (default: every link; the file
    keeps the arm's order). Returns a dict with ``header`` (a dict, the JSON
    header of the file format) and the arrays of the format (see the module
    docstring).

    ``model``: the engine's link-frame contour point of each sample: on a
    long segment the point at the sample's image position, for a run of
    short segments the point of the run's chord under the image midpoint
    (perspective), so that ``K (R model + t)`` lands on ``px``.
    """
    A, B = int(A), int(B)
    if A < 0 or B < 0:
        raise ValueError(f"--A and --B must be >= 0, got A={A}, B={B}")
    if not (math.isfinite(delta_deg) and delta_deg >= 0):
        raise ValueError(f"--delta-deg must be a non-negative number, got {delta_deg}")
    if not (math.isfinite(spacing_px) and spacing_px > 0):
        raise ValueError(f"--spacing-px must be positive, got {spacing_px}")
    if not (math.isfinite(crease_deg) and 0 <= crease_deg <= 180):
        raise ValueError(f"--crease-deg must lie in [0, 180], got {crease_deg}")
    if pivot not in PIVOTS:
        raise ValueError(f"--pivot must be one of {', '.join(PIVOTS)}, got {pivot!r}")
    chosen = select_links(arm, links)
    names = [arm.links[i].name for i in chosen]
    missing = [n for n in names if n not in T_cam_link]
    if missing:
        raise ValueError(f"no pose for link(s) {', '.join(missing)}")

    N = grid_size(A, B)
    # Templates come from the engine's C++ reference (the Vulkan kernel emits the same samples, it only scores them).
    engine = _core.TemplateEngine(arm, camera, device="cpu", spacing_px=float(spacing_px),
                                  crease_deg=float(crease_deg), near_m=float(near_m))
    poses = np.zeros((len(chosen), N, 4, 4))
    counts = np.zeros((len(chosen), N), np.int32)
    chunks = {k: [] for k in ("px", "dir", "model", "depth")}
    pivots = []

    from tqdm import tqdm
    for row, li in enumerate(tqdm(chosen, desc="templates", unit="link", disable=not progress, leave=False)):
        link = arm.links[li]
        T0 = check_pose(T_cam_link[link.name], f"pose of {link.name}")
        piv = link_pivot(link, pivot)
        pivots.append(piv.tolist())
        hyps = np.asarray(_core.viewpoint_hypotheses(T0, piv, A, B, float(delta_deg)), float)
        poses[row] = hyps
        for h in range(N):
            t = engine.template(li, hyps[h])
            k = len(t["px"])
            counts[row, h] = k
            if k == 0:
                continue
            model = np.asarray(t["model"], np.float32)
            chunks["px"].append(np.asarray(t["px"], np.float32))
            chunks["dir"].append(np.asarray(t["dir"], np.float32))
            chunks["model"].append(model.astype(np.float32))
            chunks["depth"].append(np.asarray(t["depth"], np.float32))

    flat = counts.astype(np.int64).ravel()
    offsets = (np.cumsum(flat) - flat).reshape(counts.shape)
    widths = {"px": 2, "dir": 2, "model": 3}
    arrays = {k: (np.concatenate(v) if v else np.zeros((0, widths[k]) if k in widths else (0,), np.float32))
              for k, v in chunks.items()}
    header = {
        "format": FORMAT,
        "created_by": "linktrack export-templates",
        "links": names,
        "arm": {"name": arm.name, "file": os.path.abspath(arm.source) if arm.source else None,
                "links": list(arm.link_names)},
        "camera": {"width": int(camera.width), "height": int(camera.height), "K": np.asarray(camera.K, float).tolist(),
                   "dist": [float(d) for d in camera.dist],
                   "projection": "pinhole: u = K[0,0] x/z + K[0,1] y/z + K[0,2], v = K[1,1] y/z + K[1,2]; "
                                 "dist is not applied (px are undistorted-image pixels)"},
        "grid": {"A": A, "B": B, "delta_deg": float(delta_deg), "pivot": pivot, "N": N,
                 "index": INDEX_RULE, "centre_index": grid_index(0, 0, A, B),
                 "ab": grid_ab(A, B).tolist(), "pivot_link": pivots,
                 "rotation": "virtual camera (a, b) = the camera rotated about the pivot by "
                             "Ry(b*delta) Rx(a*delta) (camera axes); poses[l, h] is the link seen from it"},
        "templates": {"spacing_px": float(spacing_px), "crease_deg": float(crease_deg), "near_m": float(near_m),
                      "made_by": "TemplateEngine C++ reference (contours.h: type-1 culling, silhouettes and "
                                 "creases, claim-6 sampling)"},
        "source": source or {},
        "poses": {"convention": "T_cam_link: p_cam = R p_link + t, R = poses[..., :3, :3], t = poses[..., :3, 3]",
                  "camera_frame": "OpenCV: x right, y down, z forward"},
        "layout": "template (l, h) = rows offsets[l, h] : offsets[l, h] + counts[l, h] of px, dir, model, depth",
        "units": {"px": "pixels, (0, 0) = centre of the top-left pixel", "dir": "unit vector (image)",
                  "model": "metres, link frame", "depth": "metres, camera-frame z",
                  "poses": "metres", "delta_deg": "degrees"},
        "totals": {"templates": int(counts.size), "points": int(flat.sum())},
    }
    return {"header": header, "poses": poses, "counts": counts, "offsets": offsets.astype(np.int64), **arrays}


def save_templates(path: str, data: Mapping) -> None:
    """Writes `data` (from make_templates) to exactly `path` (compressed .npz, written whole or not at all)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    tmp = path + ".part"
    arrays = {k: np.ascontiguousarray(data[k]) for k in ARRAYS}
    try:
        with open(tmp, "wb") as fh:  # a file object: numpy would append ".npz" to a bare name
            np.savez_compressed(fh, header=np.array(json.dumps(data["header"])), **arrays)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def load_templates(path: str) -> dict:
    """Reads a templates file: ``header`` (dict) and the arrays; ValueError for another format."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: templates file not found")
    with np.load(path, allow_pickle=False) as f:
        if "header" not in f.files:
            raise ValueError(f"{path}: not a linktrack templates file (no header)")
        header = json.loads(str(f["header"]))
        if header.get("format") != FORMAT:
            raise ValueError(f"{path}: format {header.get('format')!r}, expected {FORMAT!r}")
        missing = [k for k in ARRAYS if k not in f.files]
        if missing:
            raise ValueError(f"{path}: arrays missing: {', '.join(missing)}")
        out = {"header": header}
        out.update({k: f[k] for k in ARRAYS})
    return out


def template(data: Mapping, link: str | int, a: int = 0, b: int = 0) -> dict:
    """One template of loaded data: px, dir, model, depth and its pose T_cam_link."""
    hdr = data["header"]
    li = hdr["links"].index(link) if isinstance(link, str) else int(link)
    h = grid_index(a, b, hdr["grid"]["A"], hdr["grid"]["B"])
    s = slice(int(data["offsets"][li, h]), int(data["offsets"][li, h] + data["counts"][li, h]))
    return {"px": data["px"][s], "dir": data["dir"][s], "model": data["model"][s], "depth": data["depth"][s],
            "T_cam_link": data["poses"][li, h]}


# --------------------------------------------------------------------------
# Contact sheet

def _sheet_values(n: int, k: int) -> list[int]:
    return sorted({int(round(v)) for v in np.linspace(-n, n, k)})


def contact_sheet(data: Mapping, path: str, grid: int = 3) -> None:
    """A PNG: one row per link, one tile per (a, b) of a grid x grid sub-grid of the viewpoints.

    The default 3 x 3 shows the centre and the eight extreme corners and edges
    (a, b in {-A, 0, A} x {-B, 0, B}); larger grids make wide rows.

    Each sample is a short stroke along its contour direction, coloured by
    depth (dark = near). A link's tiles share one crop and scale, so tile to
    tile the outline turns as the viewpoint moves; + marks the pivot and a
    dotted line the image border where it crosses the crop. The row label
    gives the share of the centre template's points inside the image.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Rectangle

    hdr = data["header"]
    A, B = hdr["grid"]["A"], hdr["grid"]["B"]
    cells = [(a, b) for a in _sheet_values(A, grid) for b in _sheet_values(B, grid)]
    names = hdr["links"]
    half = 0.5 * hdr["templates"]["spacing_px"]
    K = np.asarray(hdr["camera"]["K"])
    W, H = hdr["camera"]["width"], hdr["camera"]["height"]
    cols, rows = len(cells), len(names)
    tile = 1.55
    fig, axes = plt.subplots(rows, cols, figsize=(0.35 + tile * cols, 0.55 + tile * rows), squeeze=False)
    cmap = plt.get_cmap("viridis")
    for r, name in enumerate(names):
        tmpls = [template(data, r, a, b) for a, b in cells]
        pts = np.concatenate([t["px"] for t in tmpls] + [np.zeros((0, 2), np.float32)])
        deps = np.concatenate([t["depth"] for t in tmpls] + [np.zeros(0, np.float32)])
        if len(pts):
            lo, hi = pts.min(0) - 2 * half, pts.max(0) + 2 * half
            c, s = 0.5 * (lo + hi), 0.5 * max(hi - lo) * 1.04
            d0, d1 = float(deps.min()), float(deps.max()) + 1e-9
        c_px = template(data, r, 0, 0)["px"]
        in_image = 100 * float(np.mean((c_px[:, 0] >= -0.5) & (c_px[:, 0] <= W - 0.5) & (c_px[:, 1] >= -0.5) &
                                       (c_px[:, 1] <= H - 0.5))) if len(c_px) else 0.0
        piv = np.asarray(hdr["grid"]["pivot_link"][r])
        T0 = data["poses"][r, hdr["grid"]["centre_index"]]
        pc = T0[:3, :3] @ piv + T0[:3, 3]
        piv_px = (K @ pc)[:2] / pc[2] if pc[2] > 0 else None
        for col, ((a, b), t) in enumerate(zip(cells, tmpls)):
            ax = axes[r, col]
            ax.set_xticks([])
            ax.set_yticks([])
            for sp in ax.spines.values():
                sp.set_color("#bbbbbb")
            ax.set_title(f"a={a:+d} b={b:+d}  {len(t['px'])} pts", fontsize=6.5, pad=2)
            if col == 0:
                ax.set_ylabel(f"{name}\n{in_image:.0f}% in image", fontsize=8.5)
            if not len(t["px"]):
                ax.text(0.5, 0.5, "no points", ha="center", va="center", fontsize=7, color="#999999",
                        transform=ax.transAxes)
                continue
            # The image's border (dotted), where it falls inside the crop.
            ax.add_patch(Rectangle((-0.5, -0.5), W, H, fill=False, ec="#999999", lw=0.6, ls=":"))
            seg = np.stack([t["px"] - half * t["dir"], t["px"] + half * t["dir"]], 1)
            ax.add_collection(LineCollection(seg, colors=cmap(0.85 * (t["depth"] - d0) / (d1 - d0)),
                                             linewidths=0.7, capstyle="round"))
            if piv_px is not None:
                ax.plot(*piv_px, marker="+", color="#d62728", ms=5, mew=0.8)
            ax.set_xlim(c[0] - s, c[0] + s)
            ax.set_ylim(c[1] + s, c[1] - s)  # image rows grow downwards
            ax.set_aspect("equal")
    src = hdr.get("source", {})
    where = (f"{os.path.basename(str(src.get('sequence', '')).rstrip('/'))} frame {src.get('frame')}"
             if src.get("kind") == "sequence" else "poses from files")
    fig.suptitle(f"linktrack templates: {where}; grid A={A} B={B} delta={hdr['grid']['delta_deg']:g} deg "
                 f"about the {hdr['grid']['pivot']} (+); spacing {hdr['templates']['spacing_px']:g} px; "
                 f"colour: depth, dark = near", fontsize=8.5)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.3 / (0.55 + tile * rows)), pad=0.4, h_pad=0.3, w_pad=0.2)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110, facecolor="white")
    plt.close(fig)


# --------------------------------------------------------------------------
# Command line
