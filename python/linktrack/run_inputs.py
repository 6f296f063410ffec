"""The checks of a tracking run's inputs, made before its first frame.

A run that is going to fail on its inputs fails here, in one line naming the
file or value and the problem, before the tracker is built or a frame is
tracked: every input file, the output folder, the frame range, the camera
poses against the frames, the first frame's size against the calibration.
What can only be seen later (a missing, unreadable or other-sized frame) is
that frame's problem, reported and skipped by the run.

The output folder rule: a run writes only the files of its tracking output
(see tracking_writer) and leaves everything else in the folder alone; a
folder that already holds one of those files is refused unless `overwrite`
is given, so that no earlier result is lost by a typo.

Errors: FileNotFoundError for a missing file, linktrack.Error for the rest.
"""
from __future__ import annotations

import json
import os

import numpy as np

from . import _core


def input_file(path: str, what: str) -> str:
    """`path` as a readable file; `what` says what it should hold (e.g. "camera calibration")."""
    if not path:
        raise _core.Error(f"{what}: no file given")
    if not os.path.exists(path):
        raise FileNotFoundError(f"{path}: {what} not found")
    if os.path.isdir(path):
        raise _core.Error(f"{path}: is a directory, expected the {what} file")
    if not os.access(path, os.R_OK):
        raise _core.Error(f"{path}: {what} cannot be read (permission denied)")
    return path


def json_file(path: str, what: str):
    """The parsed JSON of an input file."""
    input_file(path, what)
    try:
        with open(path) as f:
            return json.load(f)
    except (ValueError, UnicodeDecodeError) as e:
        raise _core.Error(f"{path}: {what} is not valid JSON ({e})") from None


def parse_frames(spec: str) -> tuple[int, int | None]:
    """--frames A:B (or A: or A) to (start, stop or None); a bad value names itself."""
    text = spec.strip()
    a, sep, b = text.partition(":")
    if not sep:
        b = None
    try:
        start = int(a) if a.strip() else 0
        stop = int(b) if b is not None and b.strip() else None
    except ValueError:
        raise _core.Error(f"--frames {spec!r}: expected A:B, two whole numbers (frames A to B-1), e.g. 10:50") from None
    if start < 0 or (stop is not None and stop < 0):
        raise _core.Error(f"--frames {spec}: frame numbers cannot be negative")
    if stop is not None and stop < start:
        raise _core.Error(f"--frames {spec}: the range is reversed (start {start} is after stop {stop})")
    if stop is not None and stop == start:
        raise _core.Error(f"--frames {spec}: the range is empty (stop is exclusive: {start}:{start + 1} is one frame)")
    return start, stop


def frame_range(frames, total: int, where: str) -> tuple[int, int]:
    """(start, stop) within a sequence of `total` frames; `frames` is None, (start, stop) or an "A:B" string."""
    if frames is None:
        return 0, total
    if isinstance(frames, str):
        start, stop = parse_frames(frames)
        label = f"--frames {frames}"
    else:
        try:
            start, stop = (int(v) if v is not None else None for v in frames)
        except (TypeError, ValueError):
            raise _core.Error(f"{where}: frames {frames!r}: expected (start, stop)") from None
        label = f"frames {start}:{'' if stop is None else stop}"
        if start < 0 or (stop is not None and stop < 0):
            raise _core.Error(f"{where}: {label}: frame numbers cannot be negative")
        if stop is not None and stop <= start:
            raise _core.Error(f"{where}: {label}: the range is reversed or empty (start must be below stop)")
    if stop is None:
        stop = total
    if start >= total or stop > total:
        raise _core.Error(f"{where}: {label} is outside the sequence, which has {total} frames (0:{total})")
    return start, stop


def output_folder(out_dir: str, files: list[str], overwrite: bool) -> None:
    """Checks that the run can write `files` into `out_dir` without losing anything the user has there;
    makes the folder when it does not exist."""
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise _core.Error(f"{out_dir}: exists and is not a folder (the output needs a folder)")
    parent = os.path.abspath(out_dir)
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise _core.Error(f"{out_dir}: cannot be created, {parent} is a file")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise _core.Error(f"{out_dir}: cannot be written (no permission in {parent})")
    if not os.path.isdir(out_dir):
        try:  # made now, so that a folder that cannot be made fails before the tracker is built
            os.makedirs(out_dir)
        except OSError as e:
            raise _core.Error(f"{out_dir}: cannot be created ({e.strerror})") from None
        return
    present = [f for f in files if os.path.lexists(os.path.join(out_dir, f))]
    dirs = [f for f in present if os.path.isdir(os.path.join(out_dir, f))]
    if dirs:
        raise _core.Error(f"{os.path.join(out_dir, dirs[0])}: is a directory, where the output writes a file")
    if present and not overwrite:
        shown = ", ".join(present[:4]) + (f" and {len(present) - 4} more" if len(present) > 4 else "")
        raise _core.Error(f"{out_dir}: already holds a tracking output ({shown}); give --overwrite to replace it, "
                          "or another folder")


def overlay_path(path: str, overwrite: bool) -> None:
    """An overlay video (.avi/.mp4) or image folder that can be written without losing a file."""
    if path.lower().endswith((".avi", ".mp4")):
        if os.path.isdir(path):
            raise _core.Error(f"{path}: is a directory, where the overlay video is written")
        if os.path.exists(path) and not overwrite:
            raise _core.Error(f"{path}: exists; give --overwrite to replace the overlay video, or another name")
        output_folder(os.path.dirname(os.path.abspath(path)), [], True)
        return
    output_folder(path, [], True)
    if os.path.isdir(path) and not overwrite and any(f.endswith(".png") for f in os.listdir(path)):
        raise _core.Error(f"{path}: already holds images; give --overwrite to replace the overlay frames, "
                          "or another folder")


def image_size(shape, camera, where: str) -> None:
    """A frame of shape (H, W[, 3]) against the calibration's size."""
    h, w = int(shape[0]), int(shape[1])
    if (w, h) != (camera.width, camera.height):
        raise _core.Error(f"{where}: the image is {w}x{h}, the camera calibration is {camera.width}x{camera.height}")


def pose_count(table: dict, frames: int, path: str) -> None:
    """A TUM table (frame -> pose) holds a pose for each of frames 0..frames-1."""
    missing = [i for i in range(frames) if i not in table]
    if missing:
        raise _core.Error(f"{path}: {len(table)} camera poses for {frames} frames: no pose for frame {missing[0]}"
                          + (f" and {len(missing) - 1} more" if len(missing) > 1 else ""))


def initial_poses(path: str, link_names: list[str]) -> dict:
    """link name -> (4, 4) T_world_link for every link, from a JSON file."""
    data = json_file(path, "initial poses")
    if not isinstance(data, dict):
        raise _core.Error(f"{path}: expected an object of link name -> 4x4 matrix")
    out = {}
    for name in link_names:
        if name not in data:
            raise _core.Error(f"{path}: no pose for link '{name}'")
        try:
            M = np.array(data[name], float)
        except (TypeError, ValueError):
            raise _core.Error(f"{path}: {name}: expected a 4x4 matrix of numbers") from None
        if M.shape != (4, 4) or not np.all(np.isfinite(M)):
            raise _core.Error(f"{path}: {name}: expected a 4x4 matrix of finite numbers, got shape {M.shape}")
        out[name] = M
    return out
