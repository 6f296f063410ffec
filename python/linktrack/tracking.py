"""``linktrack track``: a sequence (or a video / camera) through the tracker.

Python API::

    result = linktrack.track_sequence("SEQ_DIR", out_dir="OUT", config=None)
    result["poses"]    # dict link -> (frames, 4, 4) T_world_link
    result["states"]   # dict link -> (frames,) 'tracked' / 'filled' / 'lost'
    result["timings"]  # list of per-frame dicts (ms)

Output folder: the tracking output of tracking_writer (one TUM file per
link, status.csv, rig.csv, timings.csv, config.json), written as the frames
are tracked. Only these files are written; nothing else in the folder is
touched, and a folder that already holds one of them is refused unless
overwrite is given (run_inputs). Every input is checked before the first
frame (run_inputs); a bad frame (missing, unreadable, of another size) is
skipped and reported in ``result["problems"]``. Ctrl-C stops after the frame
being tracked, its rows written, and raises RunInterrupted.
"""
from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time

import numpy as np

from . import _core, run_inputs
from .argtypes import int_at_least, positive_float
from .frame_sources import Frame, SequenceFrames, VideoFrames
from .rosbag_source import is_bag
from .tracking_writer import STAGES, TrackingWriter, output_files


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


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C during a run; the message says how many frames were written and where."""


class _DeferredInterrupt:
    """Holds a Ctrl-C until the frame being tracked has its rows written (main thread only).

    A second Ctrl-C interrupts at once.
    """

    def __init__(self):
        self.requested = False
        self._old = None

    def _handle(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self):
        if threading.current_thread() is threading.main_thread() and \
                signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._old = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)


def _run(tracker, source, out_dir, overlay_path, quiet, sinks=()):
    """Steps the tracker over a frame source, writing each frame's rows to out_dir; returns the result dict.
    Each of `sinks` gets write(frame, stamp_ns, image, T_world_camera, step) per frame and close() at the end."""
    names = tracker.arm.link_names
    poses = {n: [] for n in names}
    states = {n: [] for n in names}
    scores = {n: [] for n in names}
    inliers = {n: [] for n in names}
    frames, rigs, timings, problems, joints = [], [], [], [], []
    joint_names = list(tracker.joint_names)
    overlay = writer = None
    blank = _blank_like(tracker)
    bar = _progress(source.total, "tracking", quiet)
    t0 = time.perf_counter()
    with _DeferredInterrupt() as interrupt:
        try:
            if out_dir:
                writer = TrackingWriter(out_dir, names, source.fps, tracker.config, joint_names)
            if overlay_path:  # opened before the first frame, so that a path it cannot write fails first
                overlay = _Overlay(overlay_path, source.fps, blank.shape[1], blank.shape[0])
            for fr in source:
                if fr.image is None:
                    # A bad frame: the tracker carries its estimate over it and reports it.
                    step = tracker.step(blank, fr.T_world_camera)
                    problems.append((fr.index, fr.problem))
                else:
                    step = tracker.step(fr.image, fr.T_world_camera)
                    if not step["frame_ok"]:
                        problems.append((fr.index, step["problem"]))
                if writer is not None:
                    writer.add(fr.index, step)
                frames.append(fr.index)
                if joint_names:
                    joints.append(np.asarray(step["joints"], float))
                for k, n in enumerate(names):
                    poses[n].append(step["poses"][k])
                    states[n].append(step["states"][k])
                    scores[n].append(float(step["scores"][k]))
                    inliers[n].append(int(step["inliers"][k]))
                rigs.append(step["rig"])
                timings.append(step["timings"])
                for sink in sinks:
                    stamp_ns = fr.stamp_ns if fr.stamp_ns is not None else int(round(fr.index / source.fps * 1e9))
                    sink.write(fr.index, stamp_ns, fr.image if fr.image is not None else blank, fr.T_world_camera, step)
                if overlay is not None:
                    base = fr.image if fr.image is not None else blank
                    caption = f"frame {fr.index}  {step['timings']['total_ms']:.1f} ms"
                    overlay.write(fr.index, _core.draw_overlay(base, step["contours"], step["states"], names, caption))
                if bar is not None:
                    bar.update(1)
                if interrupt.requested:
                    break
        except KeyboardInterrupt:
            interrupt.requested = True
        finally:
            if bar is not None:
                bar.close()
            if overlay is not None:
                overlay.close()
            if writer is not None:
                writer.close()
            for sink in sinks:
                sink.close()
    if interrupt.requested:
        if writer is None:
            raise RunInterrupted(f"interrupted after {len(frames)} frames (no output folder: nothing written)")
        span = f" (frames {frames[0]}..{frames[-1]})" if writer.frames else ""
        raise RunInterrupted(f"interrupted: {writer.frames} frames written to {out_dir}{span}")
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
        "elapsed_s": time.perf_counter() - t0,
        "device": tracker.device_name,
    }


def _blank_like(tracker):
    cam = tracker.camera
    return np.zeros((cam.height, cam.width, 3), np.uint8)


def _check_outputs(out_dir, overlay, arm, overwrite):
    if out_dir:
        joint_names = arm.kinematics.dof_names if arm.kinematics is not None else []
        run_inputs.output_folder(os.fspath(out_dir), output_files(arm.link_names, joint_names), overwrite)
    if overlay:
        run_inputs.overlay_path(os.fspath(overlay), overwrite)


def track_sequence(path, out_dir=None, config=None, overlay=None, frames=None, quiet=True, overwrite=False, sinks=()):
    """Tracks a sequence in the shared format; returns the result dict (see the module doc).

    config: None, a dict, a JSON string or a JSON file path. frames: an optional
    (start, stop) range or "A:B". Writes the tracking output to out_dir when
    given (a folder already holding one only with overwrite=True), and an
    overlay video (.avi/.mp4) or image folder when `overlay` is given.
    sinks: callables tracker -> per-frame sink (see _run), e.g. a bag writer or a Rerun view.
    """
    seq = _core.Sequence.open(os.fspath(path))
    start, stop = run_inputs.frame_range(frames, seq.frames, seq.dir)
    if start > 0 and seq.ground_truth is None:
        raise _core.Error(f"{seq.dir}: starting at frame {start} needs the ground truth for the start posture")
    _check_outputs(out_dir, overlay, seq.arm, overwrite)
    tracker = _core.Tracker(seq.arm, seq.camera, config)
    # The start posture: the initial poses at frame 0, the ground truth otherwise.
    if start == 0:
        tracker.reset(seq.initial_poses, 0, seq.fps)
    else:
        tracker.reset({n: v[start] for n, v in seq.ground_truth.items()}, start, seq.fps)
    result = _run(tracker, SequenceFrames(seq, start, stop), out_dir, overlay, quiet, [make(tracker) for make in sinks])
    result["sequence"] = seq
    return result


class _TupleFrames:
    """A source of (frame, image or None, problem, T_world_camera, stamp_ns) tuples, such as
    rosbag_source.BagSource, as a source of Frames."""

    def __init__(self, source):
        self._source = source
        self.camera, self.fps, self.total = source.camera, source.fps, source.frames

    def __iter__(self):
        for frame, image, problem, T_world_camera, stamp_ns in self._source:
            yield Frame(frame, image, T_world_camera, problem or "", stamp_ns)


def track_source(source, arm, initial_poses, out_dir=None, config=None, overlay=None, quiet=True, sinks=(),
                 overwrite=False):
    """Tracks the frames of a frame source from its frame 0 on; returns the result dict.

    source: an object with camera, fps, frames and iteration over (frame,
    image or None, problem, T_world_camera, stamp_ns), such as
    rosbag_source.BagSource. arm: linktrack.Arm; initial_poses: dict link ->
    (4, 4) T_world_link at frame 0. The rest as for track_sequence."""
    _check_outputs(out_dir, overlay, arm, overwrite)
    tracker = _core.Tracker(arm, source.camera, config)
    tracker.reset(initial_poses, 0, source.fps)
    return _run(tracker, _TupleFrames(source), out_dir, overlay, quiet, [make(tracker) for make in sinks])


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
        from .rosbag_source import BagSource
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
