"""Where a tracking run's frames come from: a sequence folder, a video file or a camera.

A source is an iterable of `Frame`s (index, image or the reason there is
none, T_world_camera, optionally a time stamp) with `fps`, `camera` and `total` (the frame count, or
None when unknown). A bad frame (missing, unreadable, of another size) is a
Frame whose image is None and whose `problem` says why: the run reports it
and goes on. What a source can check before the first frame (the first
frame's size against the calibration, a camera pose for every frame) it
checks when it is made, through run_inputs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core, run_inputs


@dataclass
class Frame:
    index: int
    image: np.ndarray | None  # (H, W, 3) uint8 RGB; None for a bad frame
    T_world_camera: np.ndarray
    problem: str = ""  # why image is None
    stamp_ns: int | None = None  # the source's time stamp; None: frame / fps


class SequenceFrames:
    """Frames start..stop-1 of an open Sequence (which checked its first image at open)."""

    def __init__(self, seq, start: int, stop: int):
        self.seq, self.start, self.stop = seq, start, stop
        self.fps, self.camera, self.total = seq.fps, seq.camera, stop - start
        self._poses = seq.camera_poses

    def __iter__(self):
        for i in range(self.start, self.stop):
            try:
                yield Frame(i, self.seq.image(i), self._poses[i])
            except (_core.Error, FileNotFoundError) as e:  # the message names the file and the problem
                yield Frame(i, None, self._poses[i], str(e))


class VideoFrames:
    """A video file or camera through `reader` (a VideoReader); `pose_of(i)` gives T_world_camera of frame i.

    The first frame is read at construction: no frame, or one of another size
    than the calibration, is an error before tracking. `limit` caps the frames.
    """

    def __init__(self, reader, name: str, camera, fps: float, pose_of, limit: int | None):
        self.name, self.camera, self.fps, self._pose_of = name, camera, fps, pose_of
        self._reader = reader
        self.total = limit
        self._first = reader.read()
        if self._first is None:
            raise _core.Error(f"{name}: no frame can be read")
        run_inputs.image_size(self._first.shape, camera, f"{name}: frame 0")

    def __iter__(self):
        image, i = self._first, 0
        self._first = None
        while image is not None and (self.total is None or i < self.total):
            h, w = image.shape[:2]
            if (w, h) != (self.camera.width, self.camera.height):
                yield Frame(i, None, self._pose_of(i), f"{self.name}: frame {i}: the image is {w}x{h}, the camera "
                                                       f"calibration is {self.camera.width}x{self.camera.height}")
            else:
                yield Frame(i, image, self._pose_of(i))
            i += 1
            if self.total is None or i < self.total:
                image = self._reader.read()
