"""`linktrack track`: its argparse set-up and handler, over the library module linktrack.tracking."""
from __future__ import annotations

import json
import numpy as np
import os

from .. import _core, run_inputs
from ..argtypes import int_at_least, positive_float
from ..frame_sources import VideoFrames
from ..rosbag_source import is_bag
from ..tracking_writer import STAGES
from ..tracking import _check_outputs, _run, track_sequence, track_source


def _sinks(args, ground_truth=None):
    """Per-frame sinks the command line asked for (--out-bag, --rerun, --rerun-save), as tracker -> sink."""
    out = []
    if getattr(args, "out_bag", None):
        from ..rosbag_writer import BagWriter
        BagWriter.check_target(args.out_bag)
        out.append(lambda tracker: BagWriter(args.out_bag, tracker, getattr(args, "world_frame", None) or "world",
                                             getattr(args, "camera_frame", None) or "camera"))
    if getattr(args, "rerun", False) or getattr(args, "rerun_save", None):
        from ..rerun_view import RerunView
        RerunView.check_available()
        out.append(lambda tracker: RerunView(tracker, spawn=args.rerun, save=args.rerun_save,
                                             ground_truth=ground_truth))
    return out


def _load_pose_source(args, fps, frames):
    """T_world_camera per frame from --camera-poses (TUM) or --camera-pose (a 4x4 JSON), checked for `frames`.

    Returns (pose_of, frames): for a source of unknown length the run stops at the last pose.
    """
    if args.camera_poses:
        path = run_inputs.input_file(args.camera_poses, "camera poses (TUM)")
        table = _core.read_tum(path, fps)
        if not table:
            raise _core.Error(f"{path}: no poses")
        if frames is None:
            frames = max(table) + 1
        run_inputs.pose_count(table, frames, path)
        return table.__getitem__, frames
    if args.camera_pose:
        M = np.array(run_inputs.json_file(args.camera_pose, "camera pose"), dtype=object)
        try:
            M = M.astype(float)
        except (TypeError, ValueError):
            raise _core.Error(f"{args.camera_pose}: expected a 4x4 matrix of numbers") from None
        if M.shape != (4, 4):
            raise _core.Error(f"{args.camera_pose}: expected a 4x4 matrix, got shape {M.shape}")
        return (lambda i: M), frames
    raise _core.Error("a video or camera needs --camera-poses TUM_FILE or --camera-pose POSE.json")


def _print_timings(timings):
    print("per-stage timings (ms, median / 90th percentile over frames):")
    for s in STAGES:
        v = np.array([t[s] for t in timings])
        print(f"  {s[:-3]:<18} {np.median(v):7.2f} / {np.percentile(v, 90):7.2f}")


def _check_config(path):
    run_inputs.input_file(path, "tracker configuration")
    return _core.check_tracker_config(path)


def _video_run(args, config):
    """The tracker and frame source of a video file or camera, every input checked."""
    src = args.source
    if args.frames:
        raise _core.Error(f"--frames {args.frames}: is for sequence folders; use --max-frames with a video or camera")
    missing = [o for o, v in (("--arm", args.arm), ("--calibration", args.calibration),
                              ("--initial-poses", args.initial_poses)) if not v]
    if missing:
        raise _core.Error(f"a video or camera needs --arm, --calibration and --initial-poses (missing: "
                          f"{', '.join(missing)})")
    arm = _core.Arm.load(run_inputs.input_file(args.arm, "arm description"))
    cam = _core.Camera.from_file(run_inputs.input_file(args.calibration, "camera calibration"))
    init = run_inputs.initial_poses(args.initial_poses, arm.link_names)
    if not (args.camera_poses or args.camera_pose):
        raise _core.Error("a video or camera needs --camera-poses TUM_FILE or --camera-pose POSE.json")
    reader = _core.VideoReader(int(src) if src.isdigit() else src)
    fps = args.fps or reader.fps or 30.0
    known = reader.frames if reader.frames > 0 and not src.isdigit() else None
    limit = min(args.max_frames, known) if args.max_frames and known else (args.max_frames or known)
    pose_of, limit = _load_pose_source(args, fps, limit)
    source = VideoFrames(reader, src if not src.isdigit() else f"camera {src}", cam, fps, pose_of, limit)
    _check_outputs(args.out, args.overlay, arm, args.overwrite)
    tracker = _core.Tracker(arm, cam, config)
    tracker.reset(init, 0, fps)
    return tracker, source


def run_cli(args) -> int:
    if args.print_config:
        print(_check_config(args.config) if args.config else _core.default_tracker_config())
        return 0
    if not args.source:
        raise _core.Error("give a sequence folder, a video file or a camera index (see --help)")
    if args.frames:
        run_inputs.parse_frames(args.frames)  # a bad value fails before anything is opened
    config = _check_config(args.config) if args.config else None
    if args.device is not None:
        cfg = json.loads(config or _core.default_tracker_config())
        cfg["device"] = args.device
        config = json.dumps(cfg)
    src = args.source
    if not (os.path.exists(src) or src.isdigit()):
        raise FileNotFoundError(f"{src}: not found (expected a sequence folder, a video file or a camera index)")
    if (os.path.isdir(src) and not is_bag(src)) or os.path.basename(src) == "sequence.json":
        gt = _core.Sequence.open(src).ground_truth if (args.rerun or args.rerun_save) else None
        res = track_sequence(src, args.out, config, args.overlay, args.frames, quiet=args.quiet,
                             overwrite=args.overwrite, sinks=_sinks(args, gt))
        seq = res["sequence"]
    elif is_bag(src):
        from ..rosbag_source import BagSource
        BagSource.check_available()
        missing = [o for o, v in (("--image-topic", args.image_topic), ("--camera-info-topic", args.camera_info_topic),
                                  ("--world-frame", args.world_frame), ("--camera-frame", args.camera_frame),
                                  ("--arm", args.arm), ("--initial-poses", args.initial_poses)) if not v]
        if missing:
            raise _core.Error(f"{src}: a ROS bag needs {', '.join(missing)}")
        arm = _core.Arm.load(run_inputs.input_file(args.arm, "arm description"))
        init = run_inputs.initial_poses(args.initial_poses, arm.link_names)
        with BagSource(src, args.image_topic, args.camera_info_topic, args.world_frame, args.camera_frame,
                       args.fps) as bag:
            res = track_source(bag, arm, init, args.out, config, args.overlay, args.quiet, _sinks(args),
                               args.overwrite)
        seq = None
    else:
        tracker, source = _video_run(args, config)
        res = _run(tracker, source, args.out, args.overlay, args.quiet, [make(tracker) for make in _sinks(args)])
        seq = None
    n = len(res["frames"])
    fps_run = n / res["elapsed_s"] if res["elapsed_s"] > 0 else float("nan")
    total = np.median([t["total_ms"] for t in res["timings"]]) if n else float("nan")
    print(f"tracked {n} frames on {res['device']}: {total:.1f} ms per frame (median), {fps_run:.1f} frames/s overall")
    problems = res["problems"]
    if problems:
        print(f"{len(problems)} bad frames (skipped, their links carried over):")
    for frame, problem in problems[:10]:
        print(f"  frame {frame}: {problem}")
    if len(problems) > 10:
        print(f"  ... and {len(problems) - 10} more")
    if args.timings and n:
        _print_timings(res["timings"])
    if args.out:
        print(f"output: {os.path.abspath(args.out)} (one TUM file per link, status.csv, rig.csv, timings.csv)")
    if args.overlay:
        print(f"overlay: {os.path.abspath(args.overlay)}")
    if args.out_bag:
        print(f"ROS 2 bag: {os.path.abspath(args.out_bag)}")
    if args.rerun_save:
        print(f"Rerun recording: {os.path.abspath(args.rerun_save)}")
    if seq is not None and seq.ground_truth is not None and args.out:
        from .. import evaluation
        r = evaluation.evaluate(seq, args.out, predicted_frames_only=True)
        print(evaluation.format_table(r))
    return 0


def register(sub) -> None:
    p = sub.add_parser("track", help="track every link of an arm through a sequence, a video or a camera",
                       description="Tracks every link of the arm. SOURCE is a sequence folder in the shared "
                                   "format, a video file or a camera index (then --arm, --calibration, "
                                   "--initial-poses and a camera-pose source are needed), or a ROS bag (a ROS 2 "
                                   "bag folder or a ROS 1 .bag: then --image-topic, --camera-info-topic, "
                                   "--world-frame, --camera-frame, --arm and --initial-poses). Every input is checked "
                                   "before the first frame; a bad frame is skipped and reported; the output is "
                                   "written frame by frame, so Ctrl-C keeps the frames done (exit 130).")
    p.add_argument("source", nargs="?", metavar="SOURCE", help="sequence folder, video file, camera index or ROS bag")
    p.add_argument("--out", metavar="OUT_DIR", help="tracking output folder (TUM per link, status.csv, ...); "
                                                    "other files in it are left alone")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a tracking output (and overlay) already in --out; without it such a folder is refused")
    p.add_argument("--config", metavar="FILE", help="tracker configuration (JSON; missing keys keep their defaults)")
    p.add_argument("--print-config", action="store_true", help="print the configuration (defaults, or --config's) and exit")
    p.add_argument("--device", help="Vulkan device name (or part of it), or 'cpu' for the C++ reference")
    p.add_argument("--overlay", metavar="PATH", help="overlay video (.avi, .mp4) or image folder")
    p.add_argument("--timings", action="store_true", help="print per-stage timings")
    p.add_argument("--frames", metavar="A:B", help="track frames A to B-1 only (sequences)")
    p.add_argument("--arm", help="arm.json or robot.urdf (video or camera input)")
    p.add_argument("--calibration", help="camera calibration: JSON, OpenCV YAML/XML or ROS camera_info")
    p.add_argument("--initial-poses", help="JSON: link name -> 4x4 T_world_link at the first frame")
    p.add_argument("--camera-poses", help="TUM file of T_world_camera per frame")
    p.add_argument("--camera-pose", help="JSON 4x4 T_world_camera for a fixed camera")
    p.add_argument("--fps", type=positive_float, help="frame rate of a video, camera or bag (default: the video's, "
                                                      "the bag's mean image rate, else 30)")
    p.add_argument("--max-frames", type=int_at_least(1), help="stop after this many frames (video or camera)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    r = p.add_argument_group("ROS bags (SOURCE a ROS 2 bag folder or a ROS 1 .bag; the 'ros' extra)")
    r.add_argument("--image-topic", help="sensor_msgs/Image (rgb8, bgr8, mono8) or CompressedImage topic")
    r.add_argument("--camera-info-topic", help="sensor_msgs/CameraInfo topic (the first message is the camera)")
    r.add_argument("--world-frame", help="tf frame of the world (the platform)")
    r.add_argument("--camera-frame", help="tf frame of the camera: its optical frame (z forward, x right, y down)")
    r.add_argument("--out-bag", metavar="PATH", help="also write the result as a ROS 2 bag (MCAP): tf per link, "
                                                     "joint states, the overlay image")
    v = p.add_argument_group("Rerun view (the 'rerun' extra)")
    v.add_argument("--rerun", action="store_true", help="show the run in the Rerun viewer (spawned)")
    v.add_argument("--rerun-save", metavar="RRD", help="write the Rerun recording to this .rrd file")
    p.set_defaults(func=run_cli)
