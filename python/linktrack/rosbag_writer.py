"""A tracking run written as a ROS 2 bag (MCAP), for Foxglove or RViz beside the recording.

Per frame, stamped with the image's stamp (from a bag: its header stamp;
otherwise frame / fps):

- ``/tf``: one ``tf2_msgs/TFMessage`` holding ``<world> -> <link>`` for every
  link of the arm (T_world_link as translation and rotation);
- ``/linktrack/joint_states``: ``sensor_msgs/JointState`` with the estimated
  joint positions, for arms with joints (the tracker names them and the step
  gives them);
- ``/linktrack/overlay``: ``sensor_msgs/Image`` (rgb8), the image with the
  matched contours drawn per link.

Python API (a per-frame sink of tracking._run)::

    w = BagWriter("run_out_bag", tracker, world_frame="world", camera_frame="camera")
    w.write(frame, stamp_ns, image, T_world_camera, step); ...; w.close()
"""
from __future__ import annotations

import os

import numpy as np

from . import _core
from .optional import require
from .tf_tree import matrix_to_quat

TF_TOPIC = "/tf"
JOINTS_TOPIC = "/linktrack/joint_states"
OVERLAY_TOPIC = "/linktrack/overlay"


class BagWriter:
    """Writes one run as a ROS 2 MCAP bag (see the module doc)."""

    @staticmethod
    def check_target(path) -> None:
        """Raises before tracking starts when the bag cannot be written (no rosbags, or the path exists)."""
        require("rosbags.rosbag2", "ros", "writing a ROS bag (--out-bag)")
        if os.path.exists(os.fspath(path)):
            raise ValueError(f"{os.fspath(path)}: already exists (a ROS 2 bag is written to a new folder)")

    def __init__(self, path, tracker, world_frame: str = "world", camera_frame: str = "camera", overlay: bool = True):
        rosbag2 = require("rosbags.rosbag2", "ros", "writing a ROS bag (--out-bag)")
        typesys = require("rosbags.typesys", "ros", "writing a ROS bag (--out-bag)")
        self.check_target(path)
        self.path = os.fspath(path)
        self.world_frame, self.camera_frame = world_frame, camera_frame
        self.names = list(tracker.arm.link_names)
        # The moving joints of a URDF arm; none for a cone-model arm.
        self.joint_names = list(getattr(tracker, "joint_names", None) or [])
        self.overlay = overlay
        self.ts = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
        T = self.ts.types
        self._Header, self._Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
        self._TFMessage, self._Stamped = T["tf2_msgs/msg/TFMessage"], T["geometry_msgs/msg/TransformStamped"]
        self._Transform, self._Vector3 = T["geometry_msgs/msg/Transform"], T["geometry_msgs/msg/Vector3"]
        self._Quaternion = T["geometry_msgs/msg/Quaternion"]
        self._JointState, self._Image = T["sensor_msgs/msg/JointState"], T["sensor_msgs/msg/Image"]
        self._writer = rosbag2.Writer(self.path, version=9, storage_plugin=rosbag2.StoragePlugin.MCAP)
        self._writer.open()
        self._tf = self._writer.add_connection(TF_TOPIC, "tf2_msgs/msg/TFMessage", typestore=self.ts)
        self._joints = None
        self._image = (self._writer.add_connection(OVERLAY_TOPIC, "sensor_msgs/msg/Image", typestore=self.ts)
                       if overlay else None)

    def _header(self, stamp_ns: int, frame_id: str):
        return self._Header(stamp=self._Time(sec=int(stamp_ns // 1_000_000_000),
                                             nanosec=int(stamp_ns % 1_000_000_000)), frame_id=frame_id)

    def _put(self, conn, stamp_ns, msg, msgtype):
        self._writer.write(conn, int(stamp_ns), self.ts.serialize_cdr(msg, msgtype))

    def write(self, frame: int, stamp_ns: int, image, T_world_camera, step) -> None:
        transforms = []
        for name, T in zip(self.names, step["poses"]):
            q = matrix_to_quat(T[:3, :3])
            transforms.append(self._Stamped(
                header=self._header(stamp_ns, self.world_frame), child_frame_id=name,
                transform=self._Transform(translation=self._Vector3(x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3])),
                                          rotation=self._Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))))
        self._put(self._tf, stamp_ns, self._TFMessage(transforms=transforms), "tf2_msgs/msg/TFMessage")
        if self.joint_names and "joints" in step:
            if self._joints is None:
                self._joints = self._writer.add_connection(JOINTS_TOPIC, "sensor_msgs/msg/JointState",
                                                           typestore=self.ts)
            empty = np.zeros(0, np.float64)
            msg = self._JointState(header=self._header(stamp_ns, ""), name=self.joint_names,
                                   position=np.asarray(step["joints"], np.float64), velocity=empty, effort=empty)
            self._put(self._joints, stamp_ns, msg, "sensor_msgs/msg/JointState")
        if self._image is not None:
            rgb = _core.draw_overlay(image, step["contours"], step["states"], self.names, f"frame {frame}")
            h, w = rgb.shape[:2]
            msg = self._Image(header=self._header(stamp_ns, self.camera_frame), height=h, width=w, encoding="rgb8",
                              is_bigendian=0, step=3 * w, data=np.ascontiguousarray(rgb).reshape(-1))
            self._put(self._image, stamp_ns, msg, "sensor_msgs/msg/Image")

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
