"""A sequence folder written as a ROS bag by a program that shares no code with linktrack's bag reader.

It reads the folder's files itself (sequence.json, the TUM camera poses, the
PNG/JPEG images with Pillow) and writes with rosbags alone: images,
camera_info and tf with the camera on a moving rig, as a robot would record
them:

    world -> rig              (/tf, moving: at every image stamp and half-way between)
    rig -> camera_link        (/tf_static: the camera's mount, x forward, y left, z up)
    camera_link -> camera_optical  (/tf_static: ROS's optical frame, z forward, x right, y down)

so that T_world_camera_optical is the sequence's T_world_camera. Used by the
tests only.
"""
from __future__ import annotations

import json
import os

import numpy as np
from PIL import Image

START_NS = 1_700_000_000_123_456_789  # a wall-clock-like start, so stamps carry seconds and nanoseconds

# camera_link (x forward, y left, z up) to the optical frame: the optical frame's axes in camera_link.
R_LINK_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
# The mount: camera_link in the rig frame (a small offset and a turn about z).
_c, _s = np.cos(0.3), np.sin(0.3)
T_RIG_LINK = np.array([[_c, -_s, 0, 0.02], [_s, _c, 0, -0.01], [0, 0, 1, 0.05], [0, 0, 0, 1.0]])


def _quat(R):
    """(x, y, z, w) of a rotation matrix (written here, not taken from linktrack): from the largest of
    w, x, y, z, the others by the off-diagonal sums, which keeps full precision at every angle."""
    tr = np.trace(R)
    cands = [tr, R[0, 0], R[1, 1], R[2, 2]]
    k = int(np.argmax(cands))
    if k == 0:
        w = np.sqrt(1 + tr) / 2
        q = [(R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w), w]
    elif k == 1:
        x = np.sqrt(1 + 2 * R[0, 0] - tr) / 2
        q = [x, (R[0, 1] + R[1, 0]) / (4 * x), (R[0, 2] + R[2, 0]) / (4 * x), (R[2, 1] - R[1, 2]) / (4 * x)]
    elif k == 2:
        y = np.sqrt(1 + 2 * R[1, 1] - tr) / 2
        q = [(R[0, 1] + R[1, 0]) / (4 * y), y, (R[1, 2] + R[2, 1]) / (4 * y), (R[0, 2] - R[2, 0]) / (4 * y)]
    else:
        z = np.sqrt(1 + 2 * R[2, 2] - tr) / 2
        q = [(R[0, 2] + R[2, 0]) / (4 * z), (R[1, 2] + R[2, 1]) / (4 * z), z, (R[1, 0] - R[0, 1]) / (4 * z)]
    q = np.array(q)
    return q / np.linalg.norm(q)


def _matrix(t, q):
    x, y, z, w = q
    T = np.eye(4)
    T[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    T[:3, 3] = t
    return T


def read_tum(path, fps):
    poses = {}
    for line in open(path):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        v = [float(x) for x in line.split()]
        q = np.array(v[4:8])
        poses[int(round(v[0] * fps))] = _matrix(v[1:4], q / np.linalg.norm(q))
    return poses


def convert(seq_dir, bag_path, storage="mcap", encoding="rgb8", compressed=False, ros1=False, tf_from_frame=0,
            frames=None):
    """Writes the sequence (its first `frames` frames, if given) as a bag; returns the topic names.
    compressed: False (sensor_msgs/Image), True (CompressedImage, PNG) or "original" (the files' bytes).
    tf_from_frame > 0 leaves the rig's tf out before that frame (those images have no T_world_camera)."""
    from rosbags.typesys import Stores, get_typestore
    meta = json.load(open(os.path.join(seq_dir, "sequence.json")))
    fps, n, cam = meta["fps"], min(meta["frames"], frames or meta["frames"]), meta["camera"]
    T_world_cam = read_tum(os.path.join(seq_dir, meta["camera_poses"]), fps)
    T_link_opt = np.eye(4)
    T_link_opt[:3, :3] = R_LINK_OPTICAL
    T_rig_opt = T_RIG_LINK @ T_link_opt
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if ros1:  # rosbags' ROS 1 store has no tf2_msgs
        from rosbags.typesys import get_types_from_msg
        ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
    M = ts.types
    Time = M["builtin_interfaces/msg/Time"]
    Header = M["std_msgs/msg/Header"]

    def header(stamp, frame_id):
        h = dict(stamp=Time(sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id=frame_id)
        if ros1:
            h["seq"] = 0
        return Header(**h)

    def tf(stamp, parent, child, T):
        q = _quat(T[:3, :3])
        return M["geometry_msgs/msg/TransformStamped"](
            header=header(stamp, parent), child_frame_id=child,
            transform=M["geometry_msgs/msg/Transform"](
                translation=M["geometry_msgs/msg/Vector3"](x=T[0, 3], y=T[1, 3], z=T[2, 3]),
                rotation=M["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])))

    def stamp_of(i):
        return START_NS + int(round(i * 1e9 / fps))

    if ros1:
        from rosbags.rosbag1 import Writer
        writer = Writer(bag_path)
        ser = ts.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer
        writer = Writer(bag_path, version=9,
                        storage_plugin=StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3)
        ser = ts.serialize_cdr
    image_type = "sensor_msgs/msg/CompressedImage" if compressed else "sensor_msgs/msg/Image"
    topics = {"image": "/camera/image_compressed" if compressed else "/camera/image_raw",
              "info": "/camera/camera_info"}
    with writer:
        def conn(topic, msgtype):
            return writer.add_connection(topic, msgtype, typestore=ts)
        c_img, c_info = conn(topics["image"], image_type), conn(topics["info"], "sensor_msgs/msg/CameraInfo")
        c_tf, c_static = conn("/tf", "tf2_msgs/msg/TFMessage"), conn("/tf_static", "tf2_msgs/msg/TFMessage")
        TF = M["tf2_msgs/msg/TFMessage"]

        def put(c, stamp, msg):
            writer.write(c, stamp, ser(msg, c.msgtype))

        put(c_static, START_NS, TF(transforms=[tf(START_NS, "rig", "camera_link", T_RIG_LINK),
                                                tf(START_NS, "camera_link", "camera_optical", T_link_opt)]))
        K = np.asarray(cam["K"], float)
        dist = list(cam.get("dist", [0.0] * 5)) + [0.0] * 5
        info_kw = dict(header=header(START_NS, "camera_optical"), height=cam["height"], width=cam["width"],
                       distortion_model="plumb_bob", d=np.array(dist[:5], float), k=K.reshape(-1),
                       r=np.eye(3).reshape(-1), p=np.c_[K, np.zeros(3)].reshape(-1), binning_x=0, binning_y=0,
                       roi=M["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                                 do_rectify=False))
        if ros1:
            info_kw = {k.upper() if k in ("d", "k", "r", "p") else k: v for k, v in info_kw.items()}
        put(c_info, START_NS, M["sensor_msgs/msg/CameraInfo"](**info_kw))
        image_dir = os.path.join(seq_dir, meta.get("image_dir", "rgb"))
        for i in range(n):
            stamp = stamp_of(i)
            for s, j in ((stamp, i), (stamp_of(i) + (stamp_of(i + 1) - stamp_of(i)) // 2, i + 0.5)):
                # The rig's tf at the image and half-way to the next (the camera pose interpolated there).
                if i < tf_from_frame or (j != i and i + 1 >= n):
                    continue
                T = T_world_cam[i] if j == i else _halfway(T_world_cam[i], T_world_cam[i + 1])
                put(c_tf, s, TF(transforms=[tf(s, "world", "rig", T @ np.linalg.inv(T_rig_opt))]))
            name = next(f for f in (f"{i:06d}.png", f"{i:06d}.jpg") if os.path.exists(os.path.join(image_dir, f)))
            path = os.path.join(image_dir, name)
            if compressed == "original":  # the file's own bytes (PNG or JPEG), as a camera driver sends them
                data = open(path, "rb").read()
                msg = M["sensor_msgs/msg/CompressedImage"](header=header(stamp, "camera_optical"),
                                                           format="png" if path.endswith(".png") else "jpeg",
                                                           data=np.frombuffer(data, np.uint8))
            elif compressed:
                msg = M["sensor_msgs/msg/CompressedImage"](header=header(stamp, "camera_optical"), format="png",
                                                           data=np.frombuffer(_png_bytes(path), np.uint8))
            else:
                rgb = np.asarray(Image.open(path).convert("RGB"))
                h, w = rgb.shape[:2]
                if encoding == "bgr8":
                    data, step = rgb[:, :, ::-1], 3 * w
                elif encoding == "mono8":
                    data, step = rgb[:, :, 0], w
                else:
                    data, step = rgb, 3 * w
                msg = M["sensor_msgs/msg/Image"](header=header(stamp, "camera_optical"), height=h, width=w,
                                                 encoding=encoding, is_bigendian=0, step=step,
                                                 data=np.ascontiguousarray(data).reshape(-1))
            put(c_img, stamp, msg)
    return topics


def _halfway(A, B):
    """A pose half-way between two (translation mean, rotation by the half angle): not the tracker's poses,
    only tf samples between the images."""
    T = np.eye(4)
    T[:3, 3] = (A[:3, 3] + B[:3, 3]) / 2
    qa, qb = _quat(A[:3, :3]), _quat(B[:3, :3])
    if qa @ qb < 0:
        qb = -qb
    q = (qa + qb) / np.linalg.norm(qa + qb)
    T[:3, :3] = _matrix([0, 0, 0], q)[:3, :3]
    return T


def _png_bytes(path):
    import io
    buf = io.BytesIO()
    Image.open(path).convert("RGB").save(buf, format="PNG")
    return buf.getvalue()
