"""``linktrack track``: a sequence (or a video / camera) through the tracker.

Python API::

    result = linktrack.track_sequence("SEQ_DIR", out_dir="OUT", config=None)
    result["poses"]    # dict link -> (frames, 4, 4) T_world_link
    result["states"]   # dict link -> (frames,) 'tracked' / 'filled' / 'lost'
    result["timings"]  # list of per-frame dicts (ms)

Output folder (the shared format's tracking output, plus extras): one TUM file
per link (``<link>.txt``, T_world_link), ``status.csv`` (frame, link, state,
score, inliers), ``rig.csv`` (the suggested ring angle and pitch per frame),
``timings.csv`` (per-stage milliseconds per frame) and ``config.json`` (the
configuration used). Only these files are written; nothing else in the
folder is touched.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

from . import _core
from .rosbag_source import is_bag

OUTPUT_FILES = ("status.csv", "rig.csv", "timings.csv", "config.json")
STAGES = ("edges_ms", "predict_ms", "match_ms", "align_ms", "reacquire_ms", "fill_ms", "refine_ms", "total_ms",
          "engine_upload_ms", "engine_dispatch_ms", "engine_readback_ms")


def _progress(total, desc, quiet):
    if quiet:
        return None
    try:
        from tqdm import tqdm
        return tqdm(total=total, desc=desc, unit="frame", file=sys.stderr, dynamic_ncols=True)
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None


class _Overlay:
    """Writes overlay frames to a video (.avi/.mp4) or to an image folder."""

    def __init__(self, path, fps, width, height):
        self.path = path
        self.video = None
        if path.lower().endswith((".avi", ".mp4")):
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
            self.video = _core.VideoWriter(path, fps, width, height)
        else:
            os.makedirs(path, exist_ok=True)

    def write(self, frame, rgb):
        if self.video is not None:
            self.video.write(rgb)
        else:
            _core.write_image(os.path.join(self.path, f"{frame:06d}.png"), rgb)

    def close(self):
        if self.video is not None:
            self.video.close()


def _write_outputs(out_dir, names, frames, poses, states, scores, inliers, rigs, timings, fps, config_json,
                   joint_names=(), joints=()):
    os.makedirs(out_dir, exist_ok=True)
    if joint_names:
        with open(os.path.join(out_dir, "joints.csv"), "w") as f:
            f.write("frame," + ",".join(joint_names) + "\n")
            for fr, q in zip(frames, joints):
                f.write(f"{fr}," + ",".join(f"{v:.9f}" for v in q) + "\n")
    for k, name in enumerate(names):
        _core.write_tum(os.path.join(out_dir, f"{name}.txt"), frames, np.asarray(poses[name]), fps,
                        f"linktrack estimate T_world_{name}")
    with open(os.path.join(out_dir, "status.csv"), "w") as f:
        f.write("frame,link,state,score,inliers\n")
        for i, fr in enumerate(frames):
            for name in names:
                f.write(f"{fr},{name},{states[name][i]},{scores[name][i]:.4f},{inliers[name][i]}\n")
    with open(os.path.join(out_dir, "rig.csv"), "w") as f:
        f.write("frame,ring_angle_deg,pitch_deg,in_view_fraction\n")
        for fr, r in zip(frames, rigs):
            f.write(f"{fr},{r['ring_angle_deg']:.3f},{r['pitch_deg']:.3f},{r['in_view_fraction']:.3f}\n")
    with open(os.path.join(out_dir, "timings.csv"), "w") as f:
        f.write("frame," + ",".join(STAGES) + "\n")
        for fr, t in zip(frames, timings):
            f.write(f"{fr}," + ",".join(f"{t[s]:.3f}" for s in STAGES) + "\n")
    with open(os.path.join(out_dir, "config.json"), "w") as f:
        f.write(config_json + "\n")


def _run(tracker, names, images, camera_poses, fps, out_dir, overlay_path, quiet, total, first_frame=0, sinks=()):
    """Steps the tracker over (frame, image) pairs, or (frame, image or None, problem, T_world_camera,
    stamp_ns) tuples from a frame source; writes outputs; returns the result dict. Each of `sinks` gets
    write(frame, stamp_ns, image, T_world_camera, step) per frame and close() at the end."""
    poses = {n: [] for n in names}
    states = {n: [] for n in names}
    scores = {n: [] for n in names}
    inliers = {n: [] for n in names}
    frames, rigs, timings, problems, joints = [], [], [], [], []
    joint_names = list(tracker.joint_names)
    overlay = None
    bar = _progress(total, "tracking", quiet)
    t0 = time.perf_counter()
    try:
        for i, item in enumerate(images):
            frame, image = item[0], item[1]
            T_world_camera = item[3] if len(item) > 3 else camera_poses(frame)
            stamp_ns = item[4] if len(item) > 4 else int(round(frame / fps * 1e9))
            if image is None:
                # An unreadable frame: the tracker reports it and carries on.
                step = tracker.step(_blank_like(tracker), T_world_camera)
                problems.append((frame, item[2] if len(item) > 2 and item[2] else "the image could not be read"))
            else:
                step = tracker.step(image, T_world_camera)
                if not step["frame_ok"]:
                    problems.append((frame, step["problem"]))
            frames.append(frame)
            if joint_names:
                joints.append(np.asarray(step["joints"], float))
            for k, n in enumerate(names):
                poses[n].append(step["poses"][k])
                states[n].append(step["states"][k])
                scores[n].append(float(step["scores"][k]))
                inliers[n].append(int(step["inliers"][k]))
            rigs.append(step["rig"])
            timings.append(step["timings"])
            if overlay_path:
                base = image if image is not None else _blank_like(tracker)
                if overlay is None:
                    overlay = _Overlay(overlay_path, fps, base.shape[1], base.shape[0])
                caption = f"frame {frame}  {step['timings']['total_ms']:.1f} ms"
                overlay.write(frame, _core.draw_overlay(base, step["contours"], step["states"], names, caption))
            for sink in sinks:
                sink.write(frame, stamp_ns, image if image is not None else _blank_like(tracker), T_world_camera, step)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        if overlay is not None:
            overlay.close()
        for sink in sinks:
            sink.close()
    elapsed = time.perf_counter() - t0
    if out_dir:
        _write_outputs(out_dir, names, frames, poses, states, scores, inliers, rigs, timings, fps, tracker.config,
                       joint_names, joints)
    return {
        "frames": frames,
        "poses": {n: np.array(v) for n, v in poses.items()},
        "joint_names": joint_names,
        "joints": np.array(joints).reshape(len(joints), len(joint_names)),
        "states": {n: np.array(v) for n, v in states.items()},
        "scores": {n: np.array(v) for n, v in scores.items()},
        "inliers": {n: np.array(v) for n, v in inliers.items()},
        "rig": rigs,
        "timings": timings,
        "problems": problems,
        "elapsed_s": elapsed,
        "device": tracker.device_name,
    }


def _blank_like(tracker):
    cam = tracker.camera
    return np.zeros((cam.height, cam.width, 3), np.uint8)


def track_sequence(path, out_dir=None, config=None, overlay=None, frames=None, quiet=True, sinks=()):
    """Tracks a sequence in the shared format; returns the result dict (see the module doc).

    config: None, a dict, a JSON string or a JSON file path. frames: an optional
    (start, stop) range. Writes the tracking output to out_dir when given, and
    an overlay video (.avi/.mp4) or image folder when `overlay` is given.
    sinks: callables tracker -> per-frame sink (see _run), e.g. a bag writer or a Rerun view.
    """
    seq = _core.Sequence.open(os.fspath(path))
    tracker = _core.Tracker(seq.arm, seq.camera, config)
    start, stop = (0, seq.frames) if frames is None else frames
    if not (0 <= start < stop <= seq.frames):
        raise ValueError(f"{seq.dir}: frames {start}:{stop} are outside the sequence (0:{seq.frames})")
    # The start posture: the initial poses at frame 0, the ground truth otherwise.
    if start == 0:
        tracker.reset(seq.initial_poses, 0, seq.fps)
    elif seq.ground_truth is not None:
        tracker.reset({n: v[start] for n, v in seq.ground_truth.items()}, start, seq.fps)
    else:
        raise ValueError(f"{seq.dir}: starting at frame {start} needs the ground truth for the start posture")
    cam_poses = seq.camera_poses

    def images():
        for i in range(start, stop):
            try:
                yield i, seq.image(i)
            except (_core.Error, FileNotFoundError):
                yield i, None

    result = _run(tracker, seq.arm.link_names, images(), lambda i: cam_poses[i], seq.fps, out_dir, overlay, quiet,
                  stop - start, start, [make(tracker) for make in sinks])
    result["sequence"] = seq
    return result


def track_source(source, arm, initial_poses, out_dir=None, config=None, overlay=None, quiet=True, sinks=()):
    """Tracks the frames of a frame source from its frame 0 on; returns the result dict.

    source: an object with camera, fps, frames and iteration over (frame,
    image or None, problem, T_world_camera, stamp_ns), such as
    rosbag_source.BagSource. arm: linktrack.Arm; initial_poses: dict link ->
    (4, 4) T_world_link at frame 0. The rest as for track_sequence."""
    tracker = _core.Tracker(arm, source.camera, config)
    tracker.reset(initial_poses, 0, source.fps)
    return _run(tracker, arm.link_names, iter(source), None, source.fps, out_dir, overlay, quiet, source.frames, 0,
                [make(tracker) for make in sinks])


def _sinks(args, ground_truth=None):
    """Per-frame sinks the command line asked for (--out-bag, --rerun, --rerun-save), as tracker -> sink."""
    out = []
    if getattr(args, "out_bag", None):
        from .rosbag_writer import BagWriter
        BagWriter.check_target(args.out_bag)
        out.append(lambda tracker: BagWriter(args.out_bag, tracker, getattr(args, "world_frame", None) or "world",
                                             getattr(args, "camera_frame", None) or "camera"))
    if getattr(args, "rerun", False) or getattr(args, "rerun_save", None):
        from .rerun_view import RerunView
        RerunView.check_available()
        out.append(lambda tracker: RerunView(tracker, spawn=args.rerun, save=args.rerun_save,
                                             ground_truth=ground_truth))
    return out


def _load_pose_source(args, fps):
    """T_world_camera per frame from --camera-poses (TUM) or --camera-pose (a 4x4 JSON)."""
    if args.camera_poses:
        table = _core.read_tum(args.camera_poses, fps)
        if not table:
            raise ValueError(f"{args.camera_poses}: no poses")

        def at(i):
            if i in table:
                return table[i]
            raise ValueError(f"{args.camera_poses}: no camera pose for frame {i}")
        return at
    if args.camera_pose:
        with open(args.camera_pose) as f:
            M = np.array(json.load(f), float)
        if M.shape != (4, 4):
            raise ValueError(f"{args.camera_pose}: expected a 4x4 matrix, got shape {M.shape}")
        return lambda i: M
    raise ValueError("a video or camera needs --camera-poses TUM_FILE or --camera-pose POSE.json")


def _print_timings(timings):
    print("per-stage timings (ms, median / 90th percentile over frames):")
    for s in STAGES:
        v = np.array([t[s] for t in timings])
        print(f"  {s[:-3]:<18} {np.median(v):7.2f} / {np.percentile(v, 90):7.2f}")


def run_cli(args) -> int:
    if args.print_config:
        print(_core.check_tracker_config(args.config) if args.config else _core.default_tracker_config())
        return 0
    if not args.source:
        raise ValueError("give a sequence folder, a video file or a camera index (see --help)")
    config = _core.check_tracker_config(args.config) if args.config else None
    if args.device is not None:
        cfg = json.loads(config or _core.default_tracker_config())
        cfg["device"] = args.device
        config = json.dumps(cfg)
    src = args.source
    if not (os.path.exists(src) or src.isdigit()):
        raise FileNotFoundError(f"{src}: not found (expected a sequence folder, a video file or a camera index)")
    if (os.path.isdir(src) and not is_bag(src)) or src.endswith("sequence.json"):
        frames = None
        if args.frames:
            a, _, b = args.frames.partition(":")
            frames = (int(a or 0), int(b)) if b else (int(a or 0), _core.Sequence.open(src).frames)
        gt = _core.Sequence.open(src).ground_truth if (args.rerun or args.rerun_save) else None
        res = track_sequence(src, args.out, config, args.overlay, frames, quiet=args.quiet, sinks=_sinks(args, gt))
        seq = res["sequence"]
    elif is_bag(src):
        from .rosbag_source import BagSource
        BagSource.check_available()
        missing = [o for o, v in (("--image-topic", args.image_topic), ("--camera-info-topic", args.camera_info_topic),
                                  ("--world-frame", args.world_frame), ("--camera-frame", args.camera_frame),
                                  ("--arm", args.arm), ("--initial-poses", args.initial_poses)) if not v]
        if missing:
            raise ValueError(f"{src}: a ROS bag needs {', '.join(missing)}")
        arm = _core.Arm.load(args.arm)
        with open(args.initial_poses) as f:
            init = {k: np.array(v, float) for k, v in json.load(f).items()}
        with BagSource(src, args.image_topic, args.camera_info_topic, args.world_frame, args.camera_frame,
                       args.fps) as bag:
            res = track_source(bag, arm, init, args.out, config, args.overlay, args.quiet, _sinks(args))
        seq = None
    else:
        if not (args.arm and args.calibration and args.initial_poses):
            raise ValueError("a video or camera needs --arm, --calibration and --initial-poses")
        arm = _core.Arm.load(args.arm)
        cam = _core.Camera.from_file(args.calibration)
        reader = _core.VideoReader(int(src) if src.isdigit() else src)
        fps = args.fps or reader.fps or 30.0
        poses_of = _load_pose_source(args, fps)
        with open(args.initial_poses) as f:
            init = {k: np.array(v, float) for k, v in json.load(f).items()}
        tracker = _core.Tracker(arm, cam, config)
        tracker.reset(init, 0, fps)
        limit = args.max_frames or (reader.frames if reader.frames > 0 else None)

        def images():
            i = 0
            while limit is None or i < limit:
                im = reader.read()
                if im is None:
                    return
                yield i, im
                i += 1
        res = _run(tracker, arm.link_names, images(), poses_of, fps, args.out, args.overlay, args.quiet, limit,
                   sinks=[make(tracker) for make in _sinks(args)])
        seq = None
    n = len(res["frames"])
    fps_run = n / res["elapsed_s"] if res["elapsed_s"] > 0 else float("nan")
    total = np.median([t["total_ms"] for t in res["timings"]]) if n else float("nan")
    print(f"tracked {n} frames on {res['device']}: {total:.1f} ms per frame (median), {fps_run:.1f} frames/s overall")
    for frame, problem in res["problems"][:10]:
        print(f"  frame {frame}: {problem}")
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
        from . import evaluation
        r = evaluation.evaluate(seq, args.out, predicted_frames_only=True)
        print(evaluation.format_table(r))
    return 0


def register(sub) -> None:
    p = sub.add_parser("track", help="track every link of an arm through a sequence, a video or a camera",
                       description="Tracks every link of the arm. SOURCE is a sequence folder in the shared "
                                   "format, a video file or a camera index (then --arm, --calibration, "
                                   "--initial-poses and a camera-pose source are needed), or a ROS bag (a ROS 2 "
                                   "bag folder or a ROS 1 .bag: then --image-topic, --camera-info-topic, "
                                   "--world-frame, --camera-frame, --arm and --initial-poses).")
    p.add_argument("source", nargs="?", metavar="SOURCE", help="sequence folder, video file, camera index or ROS bag")
    p.add_argument("--out", metavar="OUT_DIR", help="tracking output folder (TUM per link, status.csv, ...)")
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
    p.add_argument("--fps", type=float, help="frame rate of a video, camera or bag (default: the video's, the bag's "
                                             "mean image rate, else 30)")
    p.add_argument("--max-frames", type=int, help="stop after this many frames (video or camera)")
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
