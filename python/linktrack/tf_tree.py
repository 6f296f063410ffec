"""A tf tree: the transforms of /tf and /tf_static, looked up between two frames at a time.

Each tf message says ``T_parent_child`` (header.frame_id is the parent,
child_frame_id the child; the translation and rotation map child coordinates
into the parent's). Static transforms hold at every time; a dynamic one is
interpolated between the two messages around the time asked for (translation
linearly, rotation by slerp) and is not extrapolated: a time before its first
or after its last message has no transform, as in tf2. A stamp equal to a
message's gives that message's transform exactly.

Python API::

    tree = TfTree()
    tree.add("world", "rig", stamp_ns, [x, y, z], [qx, qy, qz, qw], static=False)
    tree.path("world", "camera_optical")    # the frames between, or None
    T_world_camera = tree.lookup("world", "camera_optical", stamp_ns)   # (4, 4), or raises LookupError
"""
from __future__ import annotations

import bisect
from collections import deque

import numpy as np


def quat_to_matrix(q) -> np.ndarray:
    """(qx, qy, qz, qw) -> 3x3 rotation (normalised first)."""
    x, y, z, w = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def matrix_to_quat(R) -> np.ndarray:
    """3x3 rotation -> (qx, qy, qz, qw) with qw >= 0 (Shepperd's method: stable for every angle)."""
    R = np.asarray(R, float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def slerp(q0, q1, u: float) -> np.ndarray:
    """Spherical interpolation of unit quaternions (x, y, z, w), u in [0, 1], along the shorter arc."""
    q0 = np.asarray(q0, float)
    q1 = np.asarray(q1, float)
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:  # nearly equal: the chord is the arc to rounding
        q = q0 + u * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = np.arccos(d)
    return (np.sin((1 - u) * theta) * q0 + np.sin(u * theta) * q1) / np.sin(theta)


def transform(t, q) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(q)
    T[:3, 3] = t
    return T


def _inverse(T: np.ndarray) -> np.ndarray:
    Ti = np.eye(4)
    Ti[:3, :3] = T[:3, :3].T
    Ti[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return Ti


class _Edge:
    """One parent -> child transform: static, or a time series of messages."""

    def __init__(self):
        self.static = None  # (4, 4)
        self.stamps: list[int] = []
        self.samples: list[tuple[np.ndarray, np.ndarray]] = []  # (t, q) per stamp

    def add(self, stamp_ns: int, t, q, static: bool):
        t = np.asarray(t, float)
        q = np.asarray(q, float) / np.linalg.norm(q)
        if static:
            self.static = transform(t, q)
            return
        k = bisect.bisect_left(self.stamps, stamp_ns)
        if k < len(self.stamps) and self.stamps[k] == stamp_ns:
            self.samples[k] = (t, q)  # a repeated stamp: the later message wins
        else:
            self.stamps.insert(k, stamp_ns)
            self.samples.insert(k, (t, q))

    def at(self, stamp_ns: int):
        """T_parent_child at the stamp, or a reason string when there is none."""
        if self.static is not None:
            return self.static
        k = bisect.bisect_left(self.stamps, stamp_ns)
        if k < len(self.stamps) and self.stamps[k] == stamp_ns:
            return transform(*self.samples[k])
        if k == 0 or k == len(self.stamps):
            return (f"{stamp_ns * 1e-9:.6f} s is outside its messages "
                    f"({self.stamps[0] * 1e-9:.6f} - {self.stamps[-1] * 1e-9:.6f} s)")
        a, b = self.stamps[k - 1], self.stamps[k]
        u = (stamp_ns - a) / (b - a)
        (t0, q0), (t1, q1) = self.samples[k - 1], self.samples[k]
        return transform(t0 + u * (t1 - t0), slerp(q0, q1, u))


class TfTree:
    """Transforms between named frames (see the module doc)."""

    def __init__(self):
        self._edges: dict[tuple[str, str], _Edge] = {}
        self._neighbours: dict[str, set[str]] = {}

    @property
    def frames(self) -> list[str]:
        return sorted(self._neighbours)

    def add(self, parent: str, child: str, stamp_ns: int, t, q, static: bool = False) -> None:
        parent, child = parent.lstrip("/"), child.lstrip("/")  # ROS 1 names may start with a slash
        if (child, parent) in self._edges:
            # The same link given the other way round: keep one direction.
            T = _inverse(transform(t, q))
            parent, child, t, q = child, parent, T[:3, 3], matrix_to_quat(T[:3, :3])
        self._edges.setdefault((parent, child), _Edge()).add(int(stamp_ns), t, q, static)
        self._neighbours.setdefault(parent, set()).add(child)
        self._neighbours.setdefault(child, set()).add(parent)

    def path(self, source: str, target: str) -> list[str] | None:
        """The frames from `source` to `target` through the tree (both included), or None."""
        source, target = source.lstrip("/"), target.lstrip("/")
        if source not in self._neighbours or target not in self._neighbours:
            return None
        came = {source: None}
        todo = deque([source])
        while todo:
            f = todo.popleft()
            if f == target:
                out = [f]
                while came[out[-1]] is not None:
                    out.append(came[out[-1]])
                return out[::-1]
            for n in sorted(self._neighbours[f]):
                if n not in came:
                    came[n] = f
                    todo.append(n)
        return None

    def lookup(self, target: str, source: str, stamp_ns: int) -> np.ndarray:
        """T_target_source at the stamp (maps source-frame points into the target frame).

        LookupError with the reason when the frames are not connected or a
        dynamic link of the path has no message around the stamp."""
        frames = self.path(target, source)
        if frames is None:
            raise LookupError(f"no tf path from '{target}' to '{source}' (frames: {', '.join(self.frames)})")
        T = np.eye(4)
        for a, b in zip(frames[:-1], frames[1:]):
            if (a, b) in self._edges:
                E = self._edges[(a, b)].at(stamp_ns)
                inverse = False
            else:
                E = self._edges[(b, a)].at(stamp_ns)
                inverse = True
            if isinstance(E, str):
                p, c = (b, a) if inverse else (a, b)
                raise LookupError(f"no tf '{p}' -> '{c}' at {E}")
            T = T @ (_inverse(E) if inverse else E)
        return T
