"""`linktrack synth`: its argparse set-up and handler, over the library module linktrack.synth."""
from __future__ import annotations

import argparse
from ..synth import ARM_MODELS, ARM_TYPES, SCENARIOS, generate


def run_cli(args: argparse.Namespace) -> int:
    opts = {k: getattr(args, k) for k in ("frames", "fps", "width", "height", "fx", "dist", "seed", "arm", "links", "arm_type",
                                          "tube_diameter", "arm_model", "iiwa_template", "cone_motion",
                                          "scenario", "background", "static_background", "noise", "blur",
                                          "jpeg", "jpeg_quality", "ring_radius", "ring_height", "supersample",
                                          "device")}
    opts["progress"] = not args.quiet
    r = generate(args.out_dir, **opts)
    m = r["meta"]
    print(f"wrote {r['frames']} frames ({args.width}x{args.height}, scenario {m['scenario']}, seed {m['seed']}) "
          f"to {r['dir']} in {r['seconds']:.1f} s ({1000 * r['seconds'] / r['frames']:.0f} ms/frame)")
    print(f"  max bend {m['max_bend_seen_deg']:.1f} deg, camera clearance {m['min_camera_clearance_m']:.3f} m, "
          f"mean link vertices in view {100 * m['mean_link_vertex_in_view']:.0f}%, "
          f"occluded arm pixels {100 * m['occluded_pixel_fraction']:.1f}%")
    return 0


def register(sub) -> None:
    scen_help = "; ".join(f"{k}: {v}" for k, v in SCENARIOS.items())
    p = sub.add_parser(
        "synth", help="write a synthetic sequence with ground truth",
        description="Writes a synthetic sequence in the shared format (linkseq/1) with ground truth: a URDF arm "
                    "(a universal-joint snake or the iiwa; arm/robot.urdf, gt_joints.csv, and arm/arm.json, the same "
                    "arm in the cone model), or an arm.json given with --arm, in smooth joint motion under a "
                    "multirotor, seen by a camera on the rig's ring, rendered over a distant photo environment. "
                    "Deterministic for a seed.")
    p.add_argument("out_dir", metavar="OUT_DIR", help="output folder (an earlier synth output there is replaced)")
    p.add_argument("--frames", type=int, default=200, help="number of frames (default: %(default)s)")
    p.add_argument("--fps", type=float, default=30.0,
                   help="frame rate; timestamps are frame/fps (default: %(default)s)")
    p.add_argument("--width", type=int, default=640, help="image width, pixels (default: %(default)s)")
    p.add_argument("--height", type=int, default=480, help="image height, pixels (default: %(default)s)")
    p.add_argument("--fx", type=float, default=None,
                   help="focal length in pixels, fx = fy (default: 280 * width / 640, a wide 97 x 81 deg view "
                        "at 640x480 that holds the whole arm from the ring, like the shared sample)")
    p.add_argument("--dist", metavar="K1,K2,P1,P2,K3",
                   help="lens distortion (OpenCV model), written into sequence.json and rendered (default: none; "
                        "the 'wide' scenario: -0.25,0.06,0,0,0)")
    p.add_argument("--seed", type=int, default=0,
                   help="random seed: same seed and options, same bytes (default: %(default)s)")
    p.add_argument("--arm", metavar="PATH",
                   help="use this arm instead of generating one: a robot.urdf (or a folder holding one, e.g. an earlier "
                        "synth output's arm/; moved in joint space as --arm-type says) or an arm.json (or its "
                        "folder; moved in the cone model's angles)")
    p.add_argument("--links", type=int, default=8, help="links of the generated snake arm (default: %(default)s)")
    p.add_argument("--arm-type", choices=ARM_TYPES, default="snake",
                   help="the generated arm: snake (universal joints) or iiwa (a KUKA iiwa 7 from its CAD at 0.3 "
                        "scale, revolute joints, the base fixed under the drone) (default: %(default)s)")
    p.add_argument("--tube-diameter", type=float, metavar="M",
                   help="the snake's tube diameter in metres (default 0.03; flanges 1.4 times it)")
    p.add_argument("--arm-model", choices=ARM_MODELS, default="urdf",
                   help="the arm file sequence.json names: urdf (arm/robot.urdf, joints in gt_joints.csv) or cone "
                        "(arm/arm.json, the cone-model approximation of the same arm); urdf.sequence.json and "
                        "cone.sequence.json name either (default: %(default)s)")
    p.add_argument("--cone-motion", action="store_true",
                   help="the generated snake as before URDF arms: arm.json only, moved in the cone model's angles "
                        "(ball joints within their bend cone, with roll)")
    p.add_argument("--iiwa-template", metavar="URDF",
                   help="the iiwa's robot.urdf with its meshes (default: shared/data/sample-iiwa/arm/robot.urdf)")
    p.add_argument("--scenario", default="basic",
                   help="comma-separated, combinable (default: %(default)s): " + scen_help.replace("%", "%%"))
    p.add_argument("--background", metavar="IMAGE",
                   help="a photo for the environment's walls (default: scikit-image's astronaut, coffee, chelsea "
                        "and rocket photos)")
    p.add_argument("--static-background", action="store_true",
                   help="put the photo, resized and cropped to the image, behind every frame instead of the "
                        "environment that moves with the camera")
    p.add_argument("--noise", type=float, default=2.0,
                   help="sensor noise, std in 8-bit levels at mid grey, 0 for none (default: %(default)s)")
    p.add_argument("--blur", type=float, default=0.5,
                   help="Gaussian blur sigma in pixels, 0 for none (default: %(default)s)")
    p.add_argument("--jpeg", action="store_true", help="write rgb/NNNNNN.jpg instead of .png")
    p.add_argument("--jpeg-quality", type=int, default=92, help="JPEG quality with --jpeg (default: %(default)s)")
    p.add_argument("--ring-radius", type=float, default=0.36,
                   help="camera ring radius around the body's vertical axis, m (default: %(default)s)")
    p.add_argument("--ring-height", type=float, default=-0.12,
                   help="camera ring height, world z (up), m (default: %(default)s)")
    p.add_argument("--supersample", type=int, default=2,
                   help="renderer samples per pixel side (default: %(default)s)")
    p.add_argument("--device",
                   help="renderer device: a Vulkan device name (part of it) or 'cpu' (default: the default device)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run_cli)
