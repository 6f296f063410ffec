"""Synthetic arm models in the shared format (``linkarm/1``).

:func:`make_snake_arm` writes one binary STL per link and ``arm.json`` for a
snake arm: a chain of links, each a tube between two end flanges with a
middle collar, a fork (two prongs) past its distal flange and a side housing
with a bolt, so that a link's roll about its own axis shows in the image.

Geometry of one link, in its *centred* frame (before ``frame_offset``): the
axis is z, the proximal joint at ``(0, 0, -L/2)``, the distal joint at
``(0, 0, +L/2)``; the fork reaches one flange thickness past the distal joint
(it holds the child's proximal flange). Every part is a closed surface with
outward (right-hand) winding; parts may overlap, they never share vertices,
so every edge of the welded mesh has exactly two faces.

Variants for testing readers of the format: ``frame_offset`` puts the link
frame elsewhere than the mesh centre (the file's coordinates and the joint
points move with it), ``scale`` writes the file in other units (e.g.
millimetres with ``scale=0.001``). Both leave the world geometry unchanged.

URDF arms: :func:`write_snake_urdf` describes a snake arm with universal
joints (two revolute joints through a link without geometry),
:func:`copy_urdf_arm` copies a URDF arm (the industrial arm's template) with
its meshes, and :func:`write_cone_arm` writes the cone-model approximation
(``arm.json``) of any URDF arm, in the same link frames.
"""
from __future__ import annotations

import json
import os
import shutil
from typing import Sequence, Union

import numpy as np

Number = Union[float, int]
PerLink = Union[Number, Sequence[Number]]


# --------------------------------------------------------------------------
# Closed primitives: each returns (vertices (V, 3) float64, faces (F, 3) int)
# with outward right-hand winding.

def lathe(profile: np.ndarray, sides: int) -> tuple[np.ndarray, np.ndarray]:
    """A surface of revolution about z.

    profile: (k, 2) float, (radius, z) from the bottom pole to the top pole;
    the first and last radius must be 0 (poles), so the surface is closed.
    Returns vertices (V, 3) and faces (F, 3) int64 with outward normals.
    """
    profile = np.asarray(profile, float)
    if profile[0, 0] != 0 or profile[-1, 0] != 0:
        raise ValueError("lathe: the profile must start and end on the axis (radius 0)")
    ang = 2 * np.pi * np.arange(sides) / sides
    verts, rings = [], []
    for r, z in profile:
        if r == 0:
            rings.append(np.full(sides, len(verts)))
            verts.append((0.0, 0.0, z))
        else:
            start = len(verts)
            verts.extend(zip(r * np.cos(ang), r * np.sin(ang), np.full(sides, z)))
            rings.append(start + np.arange(sides))
    faces = []
    for a, b in zip(rings[:-1], rings[1:]):
        a1, b1 = np.roll(a, -1), np.roll(b, -1)
        if a[0] != a[1]:  # not the bottom pole: the lower triangle exists
            faces.append(np.stack([a, a1, b1], 1))
        if b[0] != b[1]:  # not the top pole: the upper triangle exists
            faces.append(np.stack([a, b1, b], 1))
    return np.asarray(verts, float), np.concatenate(faces).astype(np.int64)


_BOX_FACES = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                       [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])


def box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """An axis-aligned box from corner ``lo`` (3,) to corner ``hi`` (3,): 12 triangles."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    unit = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    return lo + unit * (hi - lo), _BOX_FACES.copy()


def cylinder(radius: float, z0: float, z1: float, sides: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed cylinder about z from z0 to z1 (z0 < z1): 4 * sides triangles."""
    return lathe(np.array([[0, z0], [radius, z0], [radius, z1], [0, z1]]), sides)


def transform(part: tuple[np.ndarray, np.ndarray], R: np.ndarray, t=(0.0, 0.0, 0.0)):
    """Applies a proper rotation R (3, 3) and translation t (3,) to a part (winding stays outward)."""
    v, f = part
    return v @ np.asarray(R, float).T + np.asarray(t, float), f


def merge(parts) -> tuple[np.ndarray, np.ndarray]:
    """Concatenates parts into one vertex/face list."""
    verts, faces, n = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(f + n)
        n += len(v)
    return np.concatenate(verts), np.concatenate(faces)


def rot_z(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


_ROT_Y90 = np.array([[0, 0, 1.0], [0, 1, 0], [-1, 0, 0]])  # maps z onto x


# --------------------------------------------------------------------------
# STL

def write_binary_stl(path: str, vertices: np.ndarray, faces: np.ndarray, header: str = "linktrack armgen") -> None:
    """Writes a binary STL: vertices (V, 3) in file units, faces (F, 3) int; normals from the winding."""
    tri = vertices[faces].astype(np.float64)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    if np.any(norm[:, 0] == 0):
        raise ValueError(f"{path}: degenerate triangle in the generated mesh")
    n /= norm
    rec = np.zeros(len(faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    rec["n"] = n
    rec["v"] = tri
    with open(path, "wb") as f:
        f.write(header.encode("ascii")[:80].ljust(80, b" "))
        f.write(np.uint32(len(faces)).tobytes())
        f.write(rec.tobytes())


# --------------------------------------------------------------------------
# One link

def snake_link_parts(length: float, tube_diameter: float, flange_diameter: float, *,
                     housing: bool = True, fork: bool = True, housing_azimuth_deg: float = 0.0,
                     sides: int = 32) -> dict:
    """The closed parts of one snake link in its centred frame (metres).

    The link runs along z from the proximal joint (0, 0, -length/2) to the
    distal joint (0, 0, +length/2). The housing sits on the side at
    ``housing_azimuth_deg`` about z from +x. Returns a dict part name ->
    (vertices (V, 3) float64, faces (F, 3) int64): 'body' (tube, flanges,
    collar, fork) and, with housing, 'housing' (box and bolt) -- a renderer
    may colour them apart; :func:`snake_link_geometry` merges them.
    """
    L, rt, rf = float(length), 0.5 * float(tube_diameter), 0.5 * float(flange_diameter)
    if not (L > 0 and 0 < rt < rf):
        raise ValueError(f"snake link: need length > 0 and 0 < tube_diameter < flange_diameter, "
                         f"got length {L}, tube {2 * rt}, flange {2 * rf}")
    tf = 0.07 * L                      # flange thickness
    ch = min(0.25 * tf, 0.3 * (rf - rt))  # chamfer on the flange rims: gives crease edges in two rings
    rc = rt + 0.35 * (rf - rt)         # collar radius
    zc0, zc1 = 0.18 * L, 0.26 * L      # collar span
    h = L / 2
    profile = [
        (0, -h), (rf - ch, -h), (rf, -h + ch), (rf, -h + tf - ch), (rf - ch, -h + tf), (rt, -h + tf),
        (rt, zc0), (rc, zc0), (rc, zc1), (rt, zc1),
        (rt, h - tf), (rf - ch, h - tf), (rf, h - tf + ch), (rf, h - ch), (rf - ch, h), (0, h),
    ]
    body = [lathe(np.array(profile), sides)]
    parts = []
    if housing:
        # A box on the +x side, sunk into the tube so that it is closed to the eye, with a bolt on top.
        hx0, hx1 = 0.6 * rt, rt + 0.35 * (2 * rt)
        hw = 0.45 * (2 * rt)
        hz0, hz1 = -0.30 * L, 0.08 * L
        R = rot_z(np.radians(housing_azimuth_deg))
        parts.append(transform(box((hx0, -hw / 2, hz0), (hx1, hw / 2, hz1)), R))
        bolt_r, bolt_h = 0.25 * hw, 0.12 * (2 * rt)
        bolt = transform(cylinder(bolt_r, -0.01 * rt, bolt_h, 12), _ROT_Y90, (hx1, 0.0, 0.5 * (hz0 + hz1)))
        parts.append(transform(bolt, R))
    if fork:
        # Two prongs at +-y, rooted in the distal flange, reaching past the joint over the child's flange.
        pt, pw = 0.16 * rf, 0.55 * rf
        z0, z1 = h - tf + 0.5 * ch, h + tf
        for sgn in (-1.0, 1.0):
            y0, y1 = sorted((sgn * (rf - 0.5 * pt), sgn * (rf + 0.5 * pt)))
            body.append(box((-pw / 2, y0, z0), (pw / 2, y1, z1)))
    out = {"body": merge(body)}
    if parts:
        out["housing"] = merge(parts)
    return out


def snake_link_geometry(length: float, tube_diameter: float, flange_diameter: float, **options):
    """The closed mesh of one snake link (all its parts): vertices (V, 3) float64, faces (F, 3) int64.

    Options as :func:`snake_link_parts`. With 32 sides: 980 triangles (896
    without housing and fork).
    """
    return merge(snake_link_parts(length, tube_diameter, flange_diameter, **options).values())


# --------------------------------------------------------------------------
# The arm

def _per_link(value: PerLink, n: int, what: str) -> list[float]:
    if np.ndim(value) == 0:
        return [float(value)] * n
    out = [float(x) for x in value]
    if len(out) != n:
        raise ValueError(f"make_snake_arm: {what}: expected one value or {n}, got {len(out)}")
    return out


def make_snake_arm(out_dir: str, n_links: int = 8, link_length: PerLink = 0.088,
                   tube_diameter: PerLink = 0.03, flange_diameter: PerLink = 0.042,
                   max_bend_deg: PerLink = 30.0, housing: bool = True, fork: bool = True,
                   name: str = "snake8", *, base_world=(0.0, 0.0, -0.05), frame_offset=(0.0, 0.0, 0.0),
                   scale: float = 1.0, housing_azimuth_deg: PerLink | None = None, sides: int = 32,
                   mesh_dir: str = "meshes", parts_dir: str | None = None) -> str:
    """Writes a snake arm: ``<out_dir>/<mesh_dir>/link<i>.stl`` and ``<out_dir>/arm.json``.

    n_links: number of links in the chain (link0 is the base, its proximal
    joint at ``base_world``). link_length, tube_diameter, flange_diameter:
    metres, one value for all links or one per link. max_bend_deg: the joint
    limit, one value or one per joint (n_links - 1). frame_offset (3,):
    where the link frame's origin lies in the centred link geometry (the
    mesh file and the joint points are written relative to it). scale: the
    mesh file's unit in metres (0.001 = millimetres). housing_azimuth_deg:
    the side of each link's housing about its axis (default: 90 deg more per
    link, so that neighbouring links differ). parts_dir: also write each
    link's parts apart there as ``link<i>.<part>.stl`` (link frame, file
    units as the meshes) for renderers that colour them apart. Returns the
    path of arm.json.
    """
    n = int(n_links)
    if n < 1:
        raise ValueError(f"make_snake_arm: n_links must be at least 1, got {n_links}")
    if not scale > 0:
        raise ValueError(f"make_snake_arm: scale must be positive, got {scale}")
    lengths = _per_link(link_length, n, "link_length")
    tubes = _per_link(tube_diameter, n, "tube_diameter")
    flanges = _per_link(flange_diameter, n, "flange_diameter")
    limits = _per_link(max_bend_deg, max(n - 1, 0), "max_bend_deg") if n > 1 else []
    azimuths = (_per_link(housing_azimuth_deg, n, "housing_azimuth_deg") if housing_azimuth_deg is not None
                else [(90.0 * i) % 360.0 for i in range(n)])
    offset = np.asarray(frame_offset, float).reshape(3)
    os.makedirs(os.path.join(out_dir, mesh_dir), exist_ok=True)
    links = []
    for i in range(n):
        parts = snake_link_parts(lengths[i], tubes[i], flanges[i], housing=housing, fork=fork,
                                 housing_azimuth_deg=azimuths[i], sides=sides)
        v, f = merge(parts.values())
        v_link = v - offset  # link-frame coordinates, metres
        if parts_dir is not None:
            os.makedirs(parts_dir, exist_ok=True)
            for part, (pv, pf) in parts.items():
                write_binary_stl(os.path.join(parts_dir, f"link{i}.{part}.stl"), (pv - offset) / scale, pf)
        rel = f"{mesh_dir}/link{i}.stl"
        write_binary_stl(os.path.join(out_dir, rel), v_link / scale, f,
                         header=f"linktrack armgen {name} link{i} unit {scale:g} m")
        h = 0.5 * lengths[i]
        links.append({"name": f"link{i}", "mesh": rel, "scale": float(scale),
                      "proximal": (np.array([0, 0, -h]) - offset).round(12).tolist(),
                      "distal": (np.array([0, 0, h]) - offset).round(12).tolist()})
    arm = {
        "format": "linkarm/1",
        "name": name,
        "links": links,
        "joints": [{"parent": f"link{i}", "child": f"link{i + 1}", "max_bend_deg": limits[i]} for i in range(n - 1)],
        "base": {"link": "link0", "world": [float(x) for x in base_world]},
    }
    path = os.path.join(out_dir, "arm.json")
    with open(path, "w") as fh:
        json.dump(arm, fh, indent=1)
        fh.write("\n")
    return path


# --------------------------------------------------------------------------
# URDF arms

def universal_bend_deg(limit_rad: float) -> float:
    """The largest bend of a universal joint whose two axes each turn within +-limit_rad (deg):
    cos(bend) = cos(a) cos(b), largest at both limits."""
    return float(np.degrees(np.arccos(np.cos(limit_rad) ** 2)))


def _fmt(x) -> str:
    return " ".join(f"{float(v):.12g}" for v in np.atleast_1d(x))


def _urdf_link(name: str, mesh: str | None = None, scale: float = 1.0) -> str:
    if mesh is None:
        return f'  <link name="{name}"/>\n'
    return (f'  <link name="{name}">\n    <visual>\n      <origin xyz="0 0 0" rpy="0 0 0"/>\n'
            f'      <geometry><mesh filename="{mesh}" scale="{_fmt([scale] * 3)}"/></geometry>\n'
            f'    </visual>\n  </link>\n')


def _urdf_joint(name: str, kind: str, parent: str, child: str, xyz=(0, 0, 0), rpy=(0, 0, 0),
                axis=None, limit_rad: float | None = None) -> str:
    out = (f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
           f'    <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>\n')
    if axis is not None:
        out += f'    <axis xyz="{_fmt(axis)}"/>\n'
    if limit_rad is not None:
        out += f'    <limit lower="{-limit_rad:.12g}" upper="{limit_rad:.12g}" effort="10" velocity="3"/>\n'
    return out + "  </joint>\n"


def write_snake_urdf(arm_json: str, path: str, *, joint_limit_rad: float, mount_limit_rad: float,
                     base_yaw: float = 0.0) -> str:
    """Writes the snake arm of ``arm_json`` (from :func:`make_snake_arm`) as a URDF robot at ``path``.

    Every joint is universal: a revolute joint about the parent's x axis,
    then one about the new y axis, through a link without geometry, each
    within +-joint_limit_rad. The mount is a universal joint too (within
    +-mount_limit_rad) under a fixed joint from the ``world`` root that puts
    the mount at the arm's ``base.world``, its z axis down, turned by
    base_yaw about the vertical. Link frames and meshes are arm.json's
    (each link's axis must be its frame's z axis). Returns path.
    """
    with open(arm_json) as fh:
        arm = json.load(fh)
    links = {l["name"]: l for l in arm["links"]}
    for l in arm["links"]:
        d = np.subtract(l["distal"], l["proximal"])
        if not (d[2] > 0 and np.hypot(d[0], d[1]) < 1e-9 * d[2]):
            raise ValueError(f"{arm_json}: link '{l['name']}': its axis is not its frame's z axis; "
                             "write_snake_urdf needs links as make_snake_arm writes them")
    rel = os.path.relpath(os.path.dirname(os.path.abspath(arm_json)), os.path.dirname(os.path.abspath(path)))

    def mesh_of(l):
        return l["mesh"] if rel == "." else os.path.join(rel, l["mesh"]).replace(os.sep, "/")

    def universal(prefix, parent, xyz, limit):
        return (_urdf_joint(f"{prefix}_x", "revolute", parent, f"{prefix}_x_link", xyz=xyz, axis=(1, 0, 0),
                            limit_rad=limit) + _urdf_link(f"{prefix}_x_link")
                + _urdf_joint(f"{prefix}_y", "revolute", f"{prefix}_x_link", f"{prefix}_y_link", axis=(0, 1, 0),
                              limit_rad=limit) + _urdf_link(f"{prefix}_y_link"))

    base = links[arm["base"]["link"]]
    text = [f'<?xml version="1.0"?>\n<robot name="{arm.get("name", "snake")}">\n', _urdf_link("world"),
            _urdf_joint("mount_fixed", "fixed", "world", "mount", xyz=arm["base"]["world"], rpy=(np.pi, 0, base_yaw)),
            _urdf_link("mount"), universal("mount", "mount", (0, 0, 0), mount_limit_rad),
            _urdf_joint(f"mount_to_{base['name']}", "fixed", "mount_y_link", base["name"],
                        xyz=-np.asarray(base["proximal"], float)),
            _urdf_link(base["name"], mesh_of(base), base.get("scale", 1.0))]
    for k, j in enumerate(arm["joints"], start=1):
        parent, child = links[j["parent"]], links[j["child"]]
        text.append(universal(f"j{k}", parent["name"], parent["distal"], joint_limit_rad))
        text.append(_urdf_joint(f"j{k}_to_{child['name']}", "fixed", f"j{k}_y_link", child["name"],
                                xyz=-np.asarray(child["proximal"], float)))
        text.append(_urdf_link(child["name"], mesh_of(child), child.get("scale", 1.0)))
    text.append("</robot>\n")
    with open(path, "w") as fh:
        fh.write("".join(text))
    return path


def copy_urdf_arm(template: str, out_dir: str, *, base_yaw: float | None = None, name: str = "robot.urdf") -> str:
    """Copies a URDF arm (``template``: the .urdf, its meshes relative to it) into out_dir.

    The mesh files it names are copied to the same relative paths (they
    must lie below the URDF's folder). base_yaw: the fixed joint under the
    ``world`` root gets rpy (pi, 0, base_yaw), the arm hanging down turned
    about the vertical (None: as in the template). Returns the new URDF's path.
    """
    import xml.etree.ElementTree as ET
    if not os.path.isfile(template):
        raise FileNotFoundError(f"{template}: URDF template not found")
    src_dir = os.path.dirname(os.path.abspath(template))
    tree = ET.parse(template)
    root = tree.getroot()
    for mesh in root.iter("mesh"):
        fn = mesh.get("filename", "")
        src = os.path.normpath(os.path.join(src_dir, fn))
        if fn.startswith("package://") or os.path.isabs(fn) or not src.startswith(src_dir + os.sep):
            raise ValueError(f"{template}: mesh '{fn}': copy_urdf_arm needs meshes below the URDF's folder")
        dst = os.path.join(out_dir, fn)
        os.makedirs(os.path.dirname(dst), exist_ok=True)
        shutil.copyfile(src, dst)
    if base_yaw is not None:
        mounts = [j for j in root.iter("joint") if j.find("parent") is not None
                  and j.find("parent").get("link") == "world" and j.get("type") == "fixed"]
        if len(mounts) != 1:
            raise ValueError(f"{template}: expected one fixed joint under the 'world' link, found {len(mounts)}")
        origin = mounts[0].find("origin")
        if origin is None:
            origin = ET.SubElement(mounts[0], "origin", xyz="0 0 0")
        origin.set("rpy", _fmt((np.pi, 0.0, base_yaw)))
    os.makedirs(out_dir, exist_ok=True)
    out = os.path.join(out_dir, name)
    tree.write(out, encoding="unicode", xml_declaration=True)
    return out


def max_bend_from_limits(urdf_arm, link: int, steps: int = 9) -> float:
    """The cone model's max_bend_deg of a URDF arm link's joint: the largest angle between its axis
    and its parent link's over a grid of its joint group's positions within the limits (the
    other joints at zero), at least 1 deg (a joint that turns a link about its own axis)."""
    k = urdf_arm.kinematics
    lo, hi = np.asarray(k.lower, float), np.asarray(k.upper, float)
    q0 = np.clip(np.zeros(k.num_dofs), lo, hi)
    group = [d for d in k.group_dofs(link) if k.dof_types[d] != "prismatic"]
    parent = urdf_arm.parent_link(link)
    links = urdf_arm.links

    def axis(T, l):
        return T[l, :3, :3] @ (np.asarray(links[l].distal) - np.asarray(links[l].proximal))

    grids = [np.linspace(lo[d] if np.isfinite(lo[d]) else -np.pi, hi[d] if np.isfinite(hi[d]) else np.pi, steps)
             for d in group]
    best = 0.0
    for values in (np.array(np.meshgrid(*grids)).reshape(len(group), -1).T if group else []):
        q = q0.copy()
        q[group] = values
        T = k.forward(q)
        a, b = axis(T, link), axis(T, parent)
        c = np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1, 1)
        best = max(best, float(np.degrees(np.arccos(c))))
    return round(max(best, 1.0), 3)


def write_cone_arm(urdf_path: str, out_dir: str, mesh_dir: str = "cone_meshes") -> str:
    """Writes ``out_dir/arm.json``: the cone-model (linkarm/1) approximation of a URDF arm.

    Links keep their URDF frames: each link's merged visual mesh is written
    in its link frame in metres (``mesh_dir/<link>.stl``, scale 1), its
    proximal and distal points are those :meth:`linktrack.Arm.from_urdf`
    derives (joint point to next joint point), and each joint's bend limit
    comes from :func:`max_bend_from_limits`. Returns the path of arm.json.
    """
    from . import _core
    arm = _core.Arm.from_urdf(urdf_path)
    os.makedirs(os.path.join(out_dir, mesh_dir), exist_ok=True)
    links = []
    for l in arm.links:
        rel = f"{mesh_dir}/{l.name}.stl"
        l.mesh.write_stl(os.path.join(out_dir, rel))
        links.append({"name": l.name, "mesh": rel, "scale": 1.0,
                      "proximal": np.round(l.proximal, 12).tolist(), "distal": np.round(l.distal, 12).tolist()})
    joints = [{"parent": arm.links[j.parent].name, "child": arm.links[j.child].name,
               "max_bend_deg": max_bend_from_limits(arm, j.child)} for j in arm.joints]
    out = {"format": "linkarm/1", "name": arm.name, "links": links, "joints": joints,
           "base": {"link": arm.links[arm.base_link].name, "world": np.round(arm.base_world, 12).tolist()},
           "source": f"{os.path.basename(urdf_path)} (cone-model approximation)"}
    path = os.path.join(out_dir, "arm.json")
    with open(path, "w") as fh:
        json.dump(out, fh, indent=1)
        fh.write("\n")
    return path
