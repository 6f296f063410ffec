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

import os
import signal
import sys
import threading
import time

import numpy as np

from . import _core, run_inputs
from .frame_sources import Frame, SequenceFrames
from .tracking_writer import STAGES, TrackingWriter, output_files  # noqa: F401 (STAGES: tracking.STAGES)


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
