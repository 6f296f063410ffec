"""Forward kinematics of an arm in the shared format, and smooth joint motion.

Each link gets a *joint frame*: its origin at the link's proximal point, its
z axis along the link axis (proximal -> distal), its x axis the link frame's
x axis made orthogonal to the axis. A joint is a 2-DOF bend plus an optional
small roll: the child's joint frame is the parent's joint frame moved to the
parent's distal point, then rotated by ``exp([a_x, a_y, 0])`` (a bend of
``hypot(a_x, a_y)`` about an axis in the parent's xy plane: ``a_x`` about the
parent's x, ``a_y`` about its y) and by ``roll`` about the new axis. So the
bend between consecutive axes is exactly ``hypot(a_x, a_y)`` and each child's
proximal point meets its parent's distal point by construction.

The base link uses the same three angles relative to its rest orientation at
the mount: axis straight down (world z is up, the arm hangs along -z), rotated
about the vertical by ``base_yaw``.

Angles are radians; an angle array is ``(..., n_links, 3)`` float64 with
``[a_x, a_y, roll]`` per link (for the base link: the mount's swing and roll;
for any other link: its joint to its parent).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Chain:
    """The arm's structure as arrays, for vectorised kinematics.

    names: link names; parent: (n,) int, -1 for the base; order: links from
    the base outwards; length: (n,) joint-to-joint length (m);
    T_link_joint: (n, 4, 4) the joint frame in link coordinates;
    max_bend_deg: (n,) the joint limit to the parent (the base: inf);
    proximal, distal: (n, 3) joint points in link coordinates;
    base_world: (3,) the mount.
    """
    names: list
    parent: np.ndarray
    order: list
    length: np.ndarray
    T_link_joint: np.ndarray
    max_bend_deg: np.ndarray
    proximal: np.ndarray
    distal: np.ndarray
    base_world: np.ndarray

    @classmethod
    def from_arm(cls, arm) -> "Chain":
        """From a ``linktrack.Arm``."""
        links = arm.links
        n = len(links)
        parent = np.full(n, -1, int)
        limit = np.full(n, np.inf)
        for j in arm.joints:
            parent[j.child] = j.parent
            limit[j.child] = j.max_bend_deg
        prox = np.array([l.proximal for l in links], float)
        dist = np.array([l.distal for l in links], float)
        T = np.tile(np.eye(4), (n, 1, 1))
        for i in range(n):
            z = dist[i] - prox[i]
            z /= np.linalg.norm(z)
            x = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
            x = x - z * (x @ z)
            x /= np.linalg.norm(x)
            T[i, :3, :3] = np.stack([x, np.cross(z, x), z], 1)
            T[i, :3, 3] = prox[i]
        return cls(names=list(arm.link_names), parent=parent, order=list(arm.order),
                   length=np.linalg.norm(dist - prox, axis=1), T_link_joint=T, max_bend_deg=limit,
                   proximal=prox, distal=dist, base_world=np.asarray(arm.base_world, float))

    @property
    def n(self) -> int:
        return len(self.names)

    def children(self, i: int) -> list:
        return [int(c) for c in np.flatnonzero(self.parent == i)]

    def tip(self) -> int:
        """The leaf farthest from the base along the chain (sum of link lengths; ties: the last)."""
        reach = np.zeros(self.n)
        for i in self.order:
            reach[i] = self.length[i] + (reach[self.parent[i]] if self.parent[i] >= 0 else 0.0)
        leaves = [i for i in self.order if not self.children(i)]
        return max(leaves, key=lambda i: (reach[i], self.order.index(i)))


def _as_chain(arm_or_chain) -> Chain:
    return arm_or_chain if isinstance(arm_or_chain, Chain) else Chain.from_arm(arm_or_chain)


def exp_so3(w: np.ndarray) -> np.ndarray:
    """Rotation matrices from axis-angle vectors: (..., 3) -> (..., 3, 3)."""
    w = np.asarray(w, float)
    th = np.linalg.norm(w, axis=-1)[..., None, None]
    K = np.zeros(w.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -w[..., 2], w[..., 1], -w[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = w[..., 2], -w[..., 1], w[..., 0]
    small = th < 1e-8
    ths = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th ** 2 / 6, np.sin(ths) / ths)
    b = np.where(small, 0.5 - th ** 2 / 24, (1 - np.cos(ths)) / ths ** 2)
    return np.eye(3) + a * K + b * (K @ K)


def rest_rotation(base_yaw: float = 0.0) -> np.ndarray:
    """World rotation (3, 3) of the base joint frame at rest: z down, turned by base_yaw about world z."""
    c, s = np.cos(base_yaw), np.sin(base_yaw)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    Rx_pi = np.diag([1.0, -1.0, -1.0])
    return Rz @ Rx_pi


def joint_rotation(angles: np.ndarray) -> np.ndarray:
    """(..., 3) [a_x, a_y, roll] -> (..., 3, 3): bend exp([a_x, a_y, 0]) then roll about the new z."""
    angles = np.asarray(angles, float)
    swing = np.concatenate([angles[..., :2], np.zeros(angles.shape[:-1] + (1,))], -1)
    roll = np.zeros(angles.shape[:-1] + (3,))
    roll[..., 2] = angles[..., 2]
    return exp_so3(swing) @ exp_so3(roll)


def forward_kinematics(arm_or_chain, angles: np.ndarray, base_yaw: float = 0.0) -> np.ndarray:
    """World link poses from joint angles.

    angles: (..., n_links, 3) radians (see the module doc). Returns
    T_world_link (..., n_links, 4, 4) float64.
    """
    ch = _as_chain(arm_or_chain)
    angles = np.asarray(angles, float)
    if angles.shape[-2:] != (ch.n, 3):
        raise ValueError(f"forward_kinematics: expected angles of shape (..., {ch.n}, 3), got {angles.shape}")
    batch = angles.shape[:-2]
    R_joint = joint_rotation(angles)                       # (..., n, 3, 3)
    Tj = np.zeros(batch + (ch.n, 4, 4))                    # T_world_joint
    Tj[..., 3, 3] = 1.0
    for i in ch.order:
        p = ch.parent[i]
        if p < 0:
            Tj[..., i, :3, :3] = rest_rotation(base_yaw) @ R_joint[..., i, :, :]
            Tj[..., i, :3, 3] = ch.base_world
        else:
            Rp = Tj[..., p, :3, :3]
            Tj[..., i, :3, :3] = Rp @ R_joint[..., i, :, :]
            Tj[..., i, :3, 3] = Tj[..., p, :3, 3] + Rp[..., :, 2] * ch.length[p]
    return Tj @ np.linalg.inv(ch.T_link_joint)


def joint_points_world(arm_or_chain, T_world_link: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Proximal and distal points in the world: (..., n, 4, 4) poses -> two (..., n, 3) arrays."""
    ch = _as_chain(arm_or_chain)
    R, t = T_world_link[..., :3, :3], T_world_link[..., :3, 3]
    prox = np.einsum("...ij,...j->...i", R, np.broadcast_to(ch.proximal, t.shape)) + t
    dist = np.einsum("...ij,...j->...i", R, np.broadcast_to(ch.distal, t.shape)) + t
    return prox, dist


def joint_gaps(arm_or_chain, T_world_link: np.ndarray) -> np.ndarray:
    """Distance parent distal -> child proximal per link (m): (..., n); 0 for the base."""
    ch = _as_chain(arm_or_chain)
    prox, dist = joint_points_world(ch, T_world_link)
    gaps = np.zeros(prox.shape[:-1])
    for i in range(ch.n):
        if ch.parent[i] >= 0:
            gaps[..., i] = np.linalg.norm(prox[..., i, :] - dist[..., ch.parent[i], :], axis=-1)
    return gaps


def bend_angles_deg(arm_or_chain, T_world_link: np.ndarray) -> np.ndarray:
    """Angle between each link's axis and its parent's (deg): (..., n); 0 for the base."""
    ch = _as_chain(arm_or_chain)
    prox, dist = joint_points_world(ch, T_world_link)
    axis = dist - prox
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    out = np.zeros(axis.shape[:-1])
    for i in range(ch.n):
        if ch.parent[i] >= 0:
            c = np.clip(np.sum(axis[..., i, :] * axis[..., ch.parent[i], :], -1), -1, 1)
            out[..., i] = np.degrees(np.arccos(c))
    return out


def _sum_of_sines(rng: np.random.Generator, t: np.ndarray, count: int, f_lo: float, f_hi: float) -> np.ndarray:
    """(len(t), count) smooth signals of unit standard deviation: 3 sinusoids each, random phases."""
    k = 3
    f = rng.uniform(f_lo, f_hi, (count, k))
    ph = rng.uniform(0, 2 * np.pi, (count, k))
    amp = rng.uniform(0.5, 1.0, (count, k))
    amp /= np.sqrt(0.5 * np.sum(amp ** 2, 1, keepdims=True))  # unit RMS
    return np.sum(amp[None] * np.sin(2 * np.pi * f[None] * t[:, None, None] + ph[None]), -1)


def smooth_trajectory(arm_or_chain, frames: int, fps: float, seed: int = 0, *, speed: float = 1.0,
                      bend_fraction: float = 0.45, mount_bend_deg: float = 6.0, roll_deg: float = 3.0,
                      freq_hz: tuple[float, float] = (0.08, 0.35), limit_margin: float = 0.95) -> np.ndarray:
    """Smooth joint angles within the limits: (frames, n_links, 3) float64 radians.

    Each angle is a sum of three sinusoids with random frequencies in
    ``freq_hz`` times ``speed`` and random phases (deterministic for a seed).
    A joint's bend vector (a_x, a_y) has an RMS of ``bend_fraction`` times
    its limit and is squashed smoothly (tanh of its length) to stay below
    ``limit_margin`` times the limit; the base's mount swings by about
    ``mount_bend_deg``; the roll about each axis by about ``roll_deg``.
    """
    ch = _as_chain(arm_or_chain)
    if frames < 1 or not fps > 0 or not speed > 0:
        raise ValueError(f"smooth_trajectory: need frames >= 1, fps > 0, speed > 0 (got {frames}, {fps}, {speed})")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x6B696E]))
    t = np.arange(frames) / fps
    lo, hi = freq_hz[0] * speed, freq_hz[1] * speed
    swing = _sum_of_sines(rng, t, 2 * ch.n, lo, hi).reshape(frames, ch.n, 2) / np.sqrt(2)
    roll = _sum_of_sines(rng, t, ch.n, lo, hi)
    limit = np.radians(np.where(np.isfinite(ch.max_bend_deg), ch.max_bend_deg, 2 * mount_bend_deg / bend_fraction))
    rms = np.where(ch.parent >= 0, bend_fraction * limit, np.radians(mount_bend_deg))
    swing = swing * rms[None, :, None]
    cap = limit_margin * limit
    r = np.linalg.norm(swing, axis=-1, keepdims=True)
    squash = np.where(r > 1e-12, cap[None, :, None] * np.tanh(r / cap[None, :, None]) / np.maximum(r, 1e-12), 1.0)
    out = np.empty((frames, ch.n, 3))
    out[..., :2] = swing * squash
    out[..., 2] = np.radians(roll_deg) * roll
    return out


def joint_trajectory(lower, upper, frames: int, fps: float, seed: int = 0, *, rms, centre=None,
                     speed: float = 1.0, freq_hz: tuple[float, float] = (0.08, 0.35),
                     limit_margin: float = 0.95) -> np.ndarray:
    """Smooth joint positions within limits, for typed joints (a URDF arm): (frames, dofs) float64.

    lower, upper: (dofs,) limits (radians or metres; +-inf for a continuous
    joint). Each dof moves about ``centre`` (default: 0 clamped into the
    limits) as a sum of three sinusoids with random frequencies in
    ``freq_hz`` times ``speed`` and random phases, of RMS ``rms`` (one value
    or one per dof), squashed smoothly (tanh) so that it stays within
    ``limit_margin`` of the way from the centre to each limit.
    Deterministic for a seed.
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    if lower.shape != upper.shape or lower.ndim != 1 or np.any(lower > upper):
        raise ValueError(f"joint_trajectory: need lower <= upper of one shape (dofs,), got {lower.shape}, {upper.shape}")
    if frames < 1 or not fps > 0 or not speed > 0:
        raise ValueError(f"joint_trajectory: need frames >= 1, fps > 0, speed > 0 (got {frames}, {fps}, {speed})")
    n = len(lower)
    rms = np.broadcast_to(np.asarray(rms, float), (n,))
    c = np.clip(np.zeros(n) if centre is None else np.asarray(centre, float), lower, upper)
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x6A6F696E]))
    t = np.arange(frames) / fps
    s = _sum_of_sines(rng, t, n, freq_hz[0] * speed, freq_hz[1] * speed) * rms[None]  # (frames, n)
    # Room on each side of the centre; a joint with none (lower == upper) stays put.
    room = np.where(s >= 0, upper - c, c - lower) * limit_margin
    r = np.where(np.isfinite(room) & (room > 0), room, 1.0)
    squashed = np.where(np.isfinite(room), r * np.tanh(s / r), s)
    return c[None] + np.where(room > 0, squashed, 0.0)
