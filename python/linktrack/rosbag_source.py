"""Frames from a ROS bag: images, the camera from CameraInfo and T_world_camera from tf.

A bag is a ROS 2 bag folder (``metadata.yaml`` with MCAP or sqlite3 storage)
or a ROS 1 ``.bag`` file, read with the ``rosbags`` package (the ``ros``
extra); no ROS installation is needed.

- Images: ``sensor_msgs/Image`` in ``rgb8``, ``bgr8`` or ``mono8`` (given to
  the tracker as RGB, so a raw image reaches it unchanged), or
  ``sensor_msgs/CompressedImage`` (PNG, JPEG). One frame per image message,
  in the bag's order, numbered from 0.
- Camera: the first ``sensor_msgs/CameraInfo`` of the topic: K, width,
  height and D, whose ``plumb_bob`` (k1 k2 p1 p2 k3) and
  ``rational_polynomial`` (k1 k2 p1 p2 k3 k4 k5 k6) orders are OpenCV's, the
  order linktrack.Camera takes.
- T_world_camera: the tf chain from the world frame to the camera frame
  (``/tf`` and ``/tf_static``) at each image's header stamp, interpolated
  between tf messages (see tf_tree). The camera frame must be the camera's
  optical frame: ROS's optical-frame convention (z forward, x right, y down,
  REP 103) is the OpenCV camera frame of linktrack's sequence format, so its
  transform is used as it is. An image whose transform cannot be found is a
  bad frame: the tracker is given a blank image for it and the reason is
  reported.

Python API::

    src = BagSource("run_bag", "/camera/image_raw", "/camera/camera_info", "world", "camera_optical")
    src.camera, src.fps, src.frames, src.stamps_ns
    for frame, image, problem, T_world_camera, stamp_ns in src: ...

Bad input raises ValueError with one line before any frame is read: a
missing topic (with the image topics the bag has), a CameraInfo of another
size than the images, an unsupported encoding, no tf path between the
frames (with the frames the bag has).
"""
from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from . import _core
from .optional import require
from .tf_tree import TfTree

IMAGE_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"
TF_TOPICS = ("/tf", "/tf_static")
ENCODINGS = ("rgb8", "bgr8", "mono8")
# ROS's distortion models whose coefficients are OpenCV's k1 k2 p1 p2 k3 [k4 k5 k6], and their counts.
DISTORTION_MODELS = {"plumb_bob": 5, "rational_polynomial": 8}


def is_bag(path: str) -> bool:
    """A ROS 2 bag folder (metadata.yaml) or a ROS 1 .bag file."""
    p = os.fspath(path)
    return (os.path.isdir(p) and os.path.isfile(os.path.join(p, "metadata.yaml"))) or \
        (os.path.isfile(p) and p.endswith(".bag"))


def stamp_ns(header) -> int:
    s = header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def camera_from_info(msg, where: str) -> "_core.Camera":
    """linktrack.Camera from a sensor_msgs/CameraInfo (K row-major, D in OpenCV's order)."""
    # ROS 1 spells the fields K and D, ROS 2 k and d.
    K = np.asarray(getattr(msg, "k", None) if hasattr(msg, "k") else msg.K, float).reshape(3, 3)
    D = [float(x) for x in np.asarray(getattr(msg, "d", None) if hasattr(msg, "d") else msg.D, float)]
    model = msg.distortion_model
    if any(D):
        if model not in DISTORTION_MODELS:
            raise ValueError(f"{where}: distortion_model '{model}' is not supported "
                             f"(expected {' or '.join(DISTORTION_MODELS)})")
        D = D[:DISTORTION_MODELS[model]]
    else:
        D = []
    return _core.Camera(K, D, int(msg.width), int(msg.height))


def _decode_compressed(data, where: str) -> np.ndarray:
    from PIL import Image  # Pillow (a matplotlib dependency) decodes PNG and JPEG
    try:
        with Image.open(io.BytesIO(bytes(data))) as im:
            return np.asarray(im.convert("RGB"))
    except Exception as e:  # noqa: BLE001 - any decoder failure is a bad frame
        raise ValueError(f"{where}: the compressed image could not be decoded ({e})") from e


def image_to_rgb(msg, msgtype: str, where: str) -> np.ndarray:
    """(H, W, 3) uint8 RGB from a sensor_msgs/Image or CompressedImage; ValueError naming an
    unsupported encoding."""
    if msgtype.endswith("CompressedImage"):
        return _decode_compressed(msg.data, where)
    enc = msg.encoding
    if enc not in ENCODINGS:
        raise ValueError(f"{where}: image encoding '{enc}' is not supported (expected {', '.join(ENCODINGS)}, "
                         f"or sensor_msgs/CompressedImage)")
    h, w = int(msg.height), int(msg.width)
    c = 1 if enc == "mono8" else 3
    data = np.asarray(msg.data, np.uint8)
    if int(msg.step) < w * c or data.size < h * int(msg.step):
        raise ValueError(f"{where}: image data of {data.size} bytes does not hold {h} rows of step {msg.step} "
                         f"for {w} x {h} {enc}")
    rows = data[:h * int(msg.step)].reshape(h, int(msg.step))[:, :w * c]  # rows may be padded
    if c == 1:
        return np.repeat(rows.reshape(h, w, 1), 3, axis=2)
    im = rows.reshape(h, w, 3)
    return np.ascontiguousarray(im[:, :, ::-1]) if enc == "bgr8" else np.ascontiguousarray(im)


def _image_size(msg, msgtype: str, where: str) -> tuple[int, int]:
    if msgtype.endswith("CompressedImage"):
        im = _decode_compressed(msg.data, where)
        return im.shape[1], im.shape[0]
    return int(msg.width), int(msg.height)


class BagSource:
    """The frames of one image topic of a bag (see the module doc)."""

    @staticmethod
    def check_available() -> None:
        """MissingExtra (one line, naming the 'ros' extra) when rosbags is not installed."""
        require("rosbags.highlevel", "ros", "reading a ROS bag")

    def __init__(self, path, image_topic: str, camera_info_topic: str, world_frame: str, camera_frame: str,
                 fps: float | None = None):
        highlevel = require("rosbags.highlevel", "ros", "reading a ROS bag")
        typesys = require("rosbags.typesys", "ros", "reading a ROS bag")
        self.path = os.fspath(path)
        if not is_bag(self.path):
            raise FileNotFoundError(f"{self.path}: not a ROS bag (a ROS 2 bag folder with metadata.yaml, "
                                    f"or a ROS 1 .bag file)")
        self.image_topic, self.camera_info_topic = image_topic, camera_info_topic
        self.world_frame, self.camera_frame = world_frame, camera_frame
        # Bags that carry no message definitions (older ROS 2 sqlite3 ones) use the standard types.
        self._reader = highlevel.AnyReader([Path(self.path)],
                                           default_typestore=typesys.get_typestore(typesys.Stores.ROS2_HUMBLE))
        self._reader.open()
        try:
            self._check_and_load(fps)
        except BaseException:
            self._reader.close()
            raise

    def _connections(self, topic: str, types: tuple, what: str):
        conns = [c for c in self._reader.connections if c.topic == topic]
        if not conns:
            have = sorted({c.topic for c in self._reader.connections if c.msgtype in types})
            raise ValueError(f"{self.path}: no topic '{topic}' ({what}); the bag's {what} topics: "
                             f"{', '.join(have) if have else 'none'}")
        bad = [c.msgtype for c in conns if c.msgtype not in types]
        if bad:
            raise ValueError(f"{self.path}: topic '{topic}' is {bad[0]}, expected {' or '.join(types)}")
        return conns

    def _check_and_load(self, fps):
        r = self._reader
        self._image_conns = self._connections(self.image_topic, IMAGE_TYPES, "image")
        info_conns = self._connections(self.camera_info_topic, (CAMERA_INFO_TYPE,), "CameraInfo")
        info = next((r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=info_conns)), None)
        if info is None:
            raise ValueError(f"{self.path}: topic '{self.camera_info_topic}' has no message")
        self.camera = camera_from_info(info, f"{self.path}: {self.camera_info_topic}")

        self.tf = TfTree()
        tf_conns = [c for c in r.connections if c.topic in TF_TOPICS and c.msgtype == "tf2_msgs/msg/TFMessage"]
        for c, _, raw in r.messages(connections=tf_conns):
            for t in r.deserialize(raw, c.msgtype).transforms:
                tr, q = t.transform.translation, t.transform.rotation
                self.tf.add(t.header.frame_id, t.child_frame_id, stamp_ns(t.header), [tr.x, tr.y, tr.z],
                            [q.x, q.y, q.z, q.w], static=c.topic == "/tf_static")
        if self.tf.path(self.world_frame, self.camera_frame) is None:
            raise ValueError(f"{self.path}: no tf path between '{self.world_frame}' and '{self.camera_frame}' "
                             f"(the bag's tf frames: {', '.join(self.tf.frames) if self.tf.frames else 'none'})")

        log_stamps = [t for _, t, _ in r.messages(connections=self._image_conns)]
        if not log_stamps:
            raise ValueError(f"{self.path}: topic '{self.image_topic}' has no message")
        self.frames = len(log_stamps)
        c, _, raw = next(r.messages(connections=self._image_conns))
        first = r.deserialize(raw, c.msgtype)
        where = f"{self.path}: {self.image_topic} message 0"
        if not c.msgtype.endswith("CompressedImage"):
            image_to_rgb(first, c.msgtype, where)  # the encoding is checked before any frame is tracked
        w, h = _image_size(first, c.msgtype, where)
        if (w, h) != (self.camera.width, self.camera.height):
            raise ValueError(f"{self.path}: {self.camera_info_topic} is {self.camera.width} x {self.camera.height} "
                             f"but the images of {self.image_topic} are {w} x {h}")
        if fps is not None:
            self.fps = float(fps)
        elif self.frames > 1 and log_stamps[-1] > log_stamps[0]:
            # The recording's mean rate, to the thousandth: stamps in whole nanoseconds do not divide evenly.
            self.fps = round((self.frames - 1) * 1e9 / (log_stamps[-1] - log_stamps[0]), 3)
        else:
            self.fps = 30.0
        self.stamps_ns: dict[int, int] = {}

    def __iter__(self):
        """(frame, image or None, problem or None, T_world_camera, stamp_ns) per image message.

        For a bad frame the image is None, the problem says why, and
        T_world_camera is the last one found (identity before any)."""
        r = self._reader
        last_T = np.eye(4)
        for i, (c, t_log, raw) in enumerate(r.messages(connections=self._image_conns)):
            where = f"{self.path}: {self.image_topic} message {i}"
            msg = r.deserialize(raw, c.msgtype)
            stamp = stamp_ns(msg.header)
            self.stamps_ns[i] = stamp
            try:
                T = self.tf.lookup(self.world_frame, self.camera_frame, stamp)
            except LookupError as e:
                yield i, None, f"no T_world_camera: {e}", last_T, stamp
                continue
            last_T = T
            try:
                image = image_to_rgb(msg, c.msgtype, where)
            except ValueError as e:
                yield i, None, str(e), T, stamp
                continue
            if image.shape[:2] != (self.camera.height, self.camera.width):
                yield i, None, (f"image of {image.shape[1]} x {image.shape[0]}, the camera's is "
                                f"{self.camera.width} x {self.camera.height}"), T, stamp
                continue
            yield i, image, None, T, stamp

    def close(self):
        self._reader.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
