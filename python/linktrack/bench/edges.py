"""``linktrack bench edges``: the edge stage, part by part, beside OpenCV.

The edge stage (:class:`linktrack.EdgeExtractor` with the tracker's edge
parameters, directions on as the tracker asks for them) runs on one frame,
over the region the tracker would look at and over the whole image; in the
same rounds, in turn, OpenCV's grey Canny and exact distance transform
(``cv::distanceTransform``, DIST_L2, precise mask) of the same frame
(:func:`linktrack.opencv_edge_reference`): the least an edge-distance front
end costs on this machine. Each part's median over the rounds is reported
with the whole stage's ratio to the reference's.

Python API: :func:`bench_edges` returns the figures, :func:`tracker_region`
the region.
"""
from __future__ import annotations


import numpy as np

from .. import _core
from . import _edge_extractor, _config_dict, _machine_line, _stats, machine, sequence_source

# The parts of the stage as EdgeExtractor.process times them, in the order they run.
PARTS = (("undistort_ms", "undistort"), ("edges_ms", "colour Canny"), ("group_ms", "grouping"),
         ("directions_ms", "directions"), ("distance_ms", "distance transform"), ("total_ms", "whole stage"))
REFERENCE_PARTS = (("grey_ms", "grey"), ("canny_ms", "Canny"), ("distance_ms", "distance transform"),
                   ("total_ms", "whole"))


def tracker_region(seq, poses: dict, frame: int, margin_px: float) -> tuple[int, int, int, int]:
    """The region the tracker looks for edges in (its edge_roi) with the links at `poses`
    (name -> T_world_link) in `frame`: the box of the links' mesh boxes in the image, widened by
    the longest link's image length and margin_px, clipped to the image (x, y, width, height).
    The whole image when a box corner is behind the camera or nothing is left after clipping."""
    cam = seq.camera
    W, H = cam.width, cam.height
    whole = (0, 0, W, H)
    T_cam_world = np.linalg.inv(seq.camera_poses[frame])
    K = np.asarray(cam.K, float)
    x0 = y0 = np.inf
    x1 = y1 = -np.inf
    longest = 0.0

    def project(p):
        if p[2] < 0.01:
            return None
        q = K @ (p / p[2])
        return q[:2] if np.all(np.isfinite(q)) else None

    for name, link in zip(seq.arm.link_names, seq.arm.links):
        T = T_cam_world @ poses[name]
        lo, hi = np.asarray(link.mesh.bbox_min), np.asarray(link.mesh.bbox_max)
        for i in range(8):
            corner = np.array([hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1], hi[2] if i & 4 else lo[2], 1.0])
            px = project((T @ corner)[:3])
            if px is None:
                return whole
            x0, x1, y0, y1 = min(x0, px[0]), max(x1, px[0]), min(y0, px[1]), max(y1, px[1])
        a = project((T @ np.append(link.proximal, 1.0))[:3])
        b = project((T @ np.append(link.distal, 1.0))[:3])
        if a is not None and b is not None:
            longest = max(longest, float(np.linalg.norm(b - a)))
    m = longest + margin_px
    bx0, by0 = int(np.floor(max(x0 - m, -1.0))), int(np.floor(max(y0 - m, -1.0)))
    bx1, by1 = int(np.ceil(min(x1 + m, W + 1.0))), int(np.ceil(min(y1 + m, H + 1.0)))
    cx0, cy0, cx1, cy1 = max(bx0, 0), max(by0, 0), min(bx1, W), min(by1, H)
    if cx1 <= cx0 or cy1 <= cy0:
        return whole
    return (cx0, cy0, cx1 - cx0, cy1 - cy0)


def bench_edges(sequence: str | None = None, frame: int = 0, runs: int = 30, warmup: int = 3) -> dict:
    """Times the edge stage on one frame (see the module doc). Returns a dict: source, sequence,
    frame, size, region, machine, params, paths (label -> {part: stats}), reference ({part:
    stats}), ratio (label -> whole stage median / reference median), edge_pixels."""
    if runs < 1 or warmup < 0:
        raise ValueError(f"bench edges: runs must be at least 1 and warmup at least 0, got {runs} and {warmup}")
    with sequence_source(sequence, frame + 1) as (path, source):
        seq = _core.Sequence.open(path)
        if not 0 <= frame < seq.frames:
            raise ValueError(f"{seq.dir}: frame {frame} is outside the sequence (0..{seq.frames - 1})")
        cfg = _config_dict()
        params = dict(cfg["edges"])
        extractor = _edge_extractor(seq.camera, dict(params, directions=True))
        image = seq.image(frame)
        # The tracker's prediction at the first frame is the initial poses; later, the last estimate
        # (the ground truth of the frame before stands in for it).
        gt = seq.ground_truth
        if frame == 0 or gt is None:
            poses = seq.initial_poses
        else:
            poses = {n: gt[n][frame - 1] for n in seq.arm.link_names}
        region = tracker_region(seq, poses, frame, float(cfg["edges"]["roi_margin_px"]))
        paths = {"tracker region": region, "whole image": None}
        low, high = float(params["canny_low"]), float(params["canny_high"])
        bgr = np.ascontiguousarray(image[..., ::-1]) if image.ndim == 3 else image
        times = {label: {k: [] for k, _ in PARTS} for label in paths}
        ref = {k: [] for k, _ in REFERENCE_PARTS}
        edge_pixels = {}
        for i in range(warmup + runs):
            # In turn: a change of the machine's load hits every path alike.
            for label, roi in paths.items():
                r = extractor.process(image, roi)
                if not r["ok"]:
                    raise ValueError(f"{seq.image_path(frame)}: no usable edges ({r['problem']})")
                edge_pixels[label] = r["edge_pixels"]
                if i >= warmup:
                    for k, _ in PARTS:
                        times[label][k].append(r["timings"][k])
            t = _core.opencv_edge_reference(bgr, low, high)
            edge_pixels["reference"] = t["edge_pixels"]
            if i >= warmup:
                for k, _ in REFERENCE_PARTS:
                    ref[k].append(t[k])
    out = {"source": source, "sequence": seq.dir, "frame": frame, "size": (seq.camera.width, seq.camera.height),
           "region": region, "machine": machine(), "params": params, "runs": runs, "warmup": warmup,
           "paths": {label: {k: _stats(v) for k, v in t.items()} for label, t in times.items()},
           "reference": {k: _stats(v) for k, v in ref.items()}, "edge_pixels": edge_pixels}
    ref_median = out["reference"]["total_ms"]["median"]
    out["ratio"] = {label: p["total_ms"]["median"] / ref_median if ref_median > 0 else float("inf")
                    for label, p in out["paths"].items()}
    return out


def format_edges(r: dict) -> str:
    W, H = r["size"]
    x, y, w, h = r["region"]
    lines = [
        f"sequence: {r['sequence']} ({r['source']}), frame {r['frame']}, {W}x{H}",
        f"tracker region: x {x}, y {y}, {w}x{h} ({100 * w * h / (W * H):.0f}% of the image; the tracker's "
        "edges.roi at this frame's prediction)",
        "edge parameters (the tracker's defaults, directions on): "
        + ", ".join(f"{k} {v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else f"{k} {v}"
                    for k, v in r["params"].items()),
        _machine_line(r["machine"]),
        f"timings: medians over {r['runs']} rounds after {r['warmup']} warm-up rounds; each round runs the "
        "region, the whole image and the reference in turn (ms, the C++ clock)",
    ]
    labels = list(r["paths"])
    head = f"{'part':<22}" + "".join(f"{label:>16}" for label in labels)
    lines += ["", head, "-" * len(head)]
    for k, name in PARTS:
        lines.append(f"{name:<22}" + "".join(f"{r['paths'][label][k]['median']:16.2f}" for label in labels))
    lines.append(f"{'edge pixels kept':<22}" + "".join(f"{r['edge_pixels'][label]:16d}" for label in labels))
    lines.append("")
    lines.append("reference: OpenCV grey Canny + distanceTransform (DIST_L2, precise) of the whole frame")
    for k, name in REFERENCE_PARTS:
        lines.append(f"  {name:<20}{r['reference'][k]['median']:8.2f}")
    lines.append(f"  {'Canny edge pixels':<20}{r['edge_pixels']['reference']:8d}")
    lines.append("")
    for label in labels:
        lines.append(f"whole stage / reference, {label}: {r['ratio'][label]:.2f}")
    return "\n".join(lines)
