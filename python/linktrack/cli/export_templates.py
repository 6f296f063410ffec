"""`linktrack export-templates`: its argparse set-up and handler, over the library module linktrack.templates_export."""
from __future__ import annotations

import argparse
import numpy as np
import os
import time

from .. import _core
from ..argtypes import int_at_least
from ..templates_export import PIVOTS, check_pose, contact_sheet, make_templates, read_camera_pose, read_link_poses, save_templates


def _inputs_from_sequence(args) -> tuple:
    seq = _core.Sequence.open(args.sequence)
    fr = 0 if args.frame is None else int(args.frame)
    if not 0 <= fr < seq.frames:
        raise ValueError(f"{args.sequence}: frame {fr} is out of range (the sequence has frames 0..{seq.frames - 1})")
    T_world_camera = check_pose(seq.camera_poses[fr], f"{args.sequence}: camera pose of frame {fr}")
    gt = seq.ground_truth
    if gt is not None:
        T_world_link, used = {n: np.asarray(P[fr], float) for n, P in gt.items()}, "ground_truth"
    elif fr == 0:
        T_world_link, used = {n: np.asarray(T, float) for n, T in seq.initial_poses.items()}, "initial_poses"
    else:
        raise ValueError(f"{args.sequence}: no ground truth, so link poses are known only at frame 0 "
                         f"(the initial poses); got --frame {fr}")
    T_cam_world = np.linalg.inv(T_world_camera)
    T_cam_link = {n: T_cam_world @ check_pose(T, f"{args.sequence}: {used} of {n}, frame {fr}")
                  for n, T in T_world_link.items()}
    source = {"kind": "sequence", "sequence": os.path.abspath(seq.dir), "frame": fr, "link_poses": used,
              "T_world_camera": T_world_camera.tolist()}
    return seq.arm, seq.camera, T_cam_link, source


def _inputs_from_files(args) -> tuple:
    if not (args.camera and args.poses):
        raise ValueError("with --arm, give --camera and --poses too (or use --sequence)")
    if args.world != bool(args.camera_pose):
        raise ValueError("--world (poses are T_world_link) and --camera-pose (T_world_camera) go together")
    arm = _core.Arm.from_json(args.arm)
    camera = _core.Camera.from_file(args.camera)
    poses = read_link_poses(args.poses)
    unknown = [n for n in poses if n not in arm.link_names]
    if unknown:
        raise ValueError(f"{args.poses}: link {unknown[0]!r} is not in the arm "
                         f"(its links: {', '.join(arm.link_names)})")
    source = {"kind": "files", "arm": os.path.abspath(args.arm), "camera": os.path.abspath(args.camera),
              "poses": os.path.abspath(args.poses), "poses_are": "T_world_link" if args.world else "T_cam_link"}
    if args.world:
        T_world_camera = read_camera_pose(args.camera_pose)
        poses = {n: np.linalg.inv(T_world_camera) @ T for n, T in poses.items()}
        source["camera_pose"] = args.camera_pose
        source["T_world_camera"] = T_world_camera.tolist()
    return arm, camera, poses, source


def run_cli(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    if args.sequence:
        if args.arm or args.camera or args.poses or args.world or args.camera_pose:
            raise ValueError("--sequence takes the arm, the camera and the poses from the sequence: "
                             "drop --arm/--camera/--poses/--world/--camera-pose")
        arm, camera, T_cam_link, source = _inputs_from_sequence(args)
    else:
        if not args.arm:
            raise ValueError("give --sequence SEQ_DIR, or --arm ARM.json --camera CAM --poses POSES.json")
        if args.frame is not None:
            raise ValueError("--frame goes with --sequence")
        arm, camera, T_cam_link, source = _inputs_from_files(args)
    links = args.links.split(",") if args.links is not None else None
    data = make_templates(arm, camera, T_cam_link, A=args.A, B=args.B, delta_deg=args.delta_deg,
                          pivot=args.pivot, spacing_px=args.spacing_px, crease_deg=args.crease_deg,
                          links=links, source=source, progress=not args.quiet)
    save_templates(args.out, data)
    if args.sheet:
        contact_sheet(data, args.sheet)
    hdr = data["header"]
    n_l, N, P = len(hdr["links"]), hdr["grid"]["N"], hdr["totals"]["points"]
    if source["kind"] == "sequence":
        what = {"ground_truth": "ground truth", "initial_poses": "initial poses"}[source["link_poses"]]
        origin = f"link poses: {what} of frame {source['frame']}"
    else:
        origin = f"link poses: {source['poses_are']} from {args.poses}"
    print(f"{n_l} links x {N} viewpoints = {n_l * N} templates, {P} points "
          f"({P / max(n_l * N, 1):.0f} per template); {origin}")
    size = os.path.getsize(args.out)
    print(f"wrote {args.out} ({size / 1e6:.2f} MB)" + (f" and {args.sheet}" if args.sheet else "") +
          f" in {time.perf_counter() - t0:.1f} s")
    return 0


def register(sub) -> None:
    p = sub.add_parser(
        "export-templates", help="write every link's templates on the viewpoint grid to one .npz",
        description="Writes the templates (method steps 6-10) of every link at one predicted pose: the "
                    "(2A+1)(2B+1) viewpoint hypotheses T_cam_link around it and each one's sampled contour "
                    "points (pixel, image direction, link-frame point, depth), in the linktrack-templates/1 "
                    "format (an .npz that plain NumPy reads; see docs/templates-format.md). Templates come "
                    "from the engine's C++ reference, so no device is involved.")
    p.add_argument("out", metavar="OUT.npz", help="output file (written as named)")
    src = p.add_argument_group("input: a sequence, or an arm + camera + poses")
    src.add_argument("--sequence", metavar="SEQ_DIR",
                     help="sequence folder (or its sequence.json): arm, camera, the camera pose of --frame and the "
                          "link poses of that frame (ground truth when the sequence has it, else the initial poses, "
                          "frame 0 only)")
    src.add_argument("--frame", type=int, metavar="I", help="with --sequence: the frame (default: 0)")
    src.add_argument("--arm", metavar="ARM.json", help="arm file (linkarm/1)")
    src.add_argument("--camera", metavar="CAM", help="camera: JSON (sequence.json or a camera block), OpenCV "
                                                     "YAML/XML calibration or ROS camera_info YAML")
    src.add_argument("--poses", metavar="POSES.json",
                     help="JSON object link name -> 4x4 T_cam_link (T_world_link with --world)")
    src.add_argument("--world", action="store_true", help="--poses holds T_world_link; needs --camera-pose")
    src.add_argument("--camera-pose", metavar="POSE",
                     help="T_world_camera: a 4x4 JSON file, a file with one TUM line, or the TUM line itself "
                          "('tx ty tz qx qy qz qw', optionally after a timestamp)")
    g = p.add_argument_group("viewpoint grid and templates")
    g.add_argument("--A", type=int_at_least(0), default=7, help="latitude steps each side (default: %(default)s)")
    g.add_argument("--B", type=int_at_least(0), default=7, help="longitude steps each side (default: %(default)s)")
    g.add_argument("--delta-deg", type=float, default=1.0, help="grid step, degrees (default: %(default)s)")
    g.add_argument("--pivot", choices=PIVOTS, default="centre",
                   help="rotate about the mesh's bounding-box centre or the proximal joint (default: %(default)s)")
    g.add_argument("--spacing-px", type=float, default=3.0, help="sample spacing, pixels (default: %(default)s)")
    g.add_argument("--crease-deg", type=float, default=35.0,
                   help="dihedral angle above which an edge is a crease (default: %(default)s)")
    g.add_argument("--links", metavar="NAME,NAME", help="only these links (default: all)")
    o = p.add_argument_group("output")
    o.add_argument("--sheet", metavar="SHEET.png", help="also draw a contact sheet of the templates")
    o.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run_cli)
