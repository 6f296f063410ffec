"""A tracking run in the Rerun viewer (the ``rerun`` extra), on the ``frame`` timeline.

Entities:

- ``world/camera``: T_world_camera and the camera's frustum (a Pinhole; its
  frame is the OpenCV camera frame, x right, y down, z forward);
  ``world/camera/image`` the camera image, ``world/camera/image/contours/<link>``
  the matched contour samples of each link, coloured by state (tracked green,
  filled amber, lost red);
- ``edges``: the edge image the tracker matched against (undistorted);
- ``world/estimate/<link>``: the link's mesh at its estimated pose;
  ``world/truth/<link>`` at the ground truth where the sequence has it;
- ``scores/<link>``, ``inliers/<link>``: each link's score and inlier count;
  ``timings/<stage>``: the per-stage milliseconds.

Python API (a per-frame sink of tracking._run)::

    view = RerunView(tracker, save="run.rrd", ground_truth=seq.ground_truth)
    view.write(frame, stamp_ns, image, T_world_camera, step); ...; view.close()

    log_evaluation(seq, poses, save="eval.rrd")   # estimate and truth side by side over time
"""
from __future__ import annotations

import json

import numpy as np

from . import _core
from .optional import require

STATE_COLOURS = {"tracked": (40, 200, 60), "filled": (240, 170, 30), "lost": (220, 40, 40)}
ESTIMATE_COLOUR = (90, 150, 230)
TRUTH_COLOUR = (200, 200, 200)


def _rr():
    return require("rerun", "rerun", "the Rerun view (--rerun, --rerun-save)")


def _start(app: str, spawn: bool, save: str | None):
    """A recording stream of its own (not the global one), to the viewer and/or a file."""
    rr = _rr()
    rec = rr.RecordingStream(app)
    sinks = []
    if save:
        sinks.append(rr.FileSink(save))
    if spawn:
        rec.spawn(connect=not sinks)
        if sinks:
            sinks.append(rr.GrpcSink())
    if sinks:
        rec.set_sinks(*sinks)
    return rr, rec


def _log_meshes(rr, rec, arm, root: str, colour) -> None:
    for link in arm.links:
        m = link.mesh
        rec.log(f"{root}/{link.name}", rr.Mesh3D(vertex_positions=np.asarray(m.vertices, np.float32),
                                                  triangle_indices=np.asarray(m.triangles, np.uint32),
                                                  vertex_normals=np.asarray(m.normals, np.float32),
                                                  albedo_factor=colour), static=True)


def _log_pose(rr, rec, path: str, T) -> None:
    T = np.asarray(T, float)
    rec.log(path, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))


class RerunView:
    """Logs each tracked frame to Rerun (see the module doc)."""

    @staticmethod
    def check_available() -> None:
        _rr()

    def __init__(self, tracker, spawn: bool = False, save: str | None = None, ground_truth=None,
                 app: str = "linktrack"):
        self.rr, self.rec = _start(app, spawn, save)
        rr, rec = self.rr, self.rec
        self.names = list(tracker.arm.link_names)
        self.ground_truth = ground_truth
        cam = tracker.camera
        edges = json.loads(tracker.config).get("edges", {})
        # roi and roi_margin_px say where the tracker looks; the extractor itself takes the rest.
        self.edges = _core.EdgeExtractor(cam, **{k: v for k, v in edges.items() if k not in ("roi", "roi_margin_px")})
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("world/camera", rr.Pinhole(image_from_camera=np.asarray(cam.K, float), width=cam.width,
                                           height=cam.height, camera_xyz=rr.ViewCoordinates.RDF), static=True)
        _log_meshes(rr, rec, tracker.arm, "world/estimate", ESTIMATE_COLOUR)
        if ground_truth is not None:
            _log_meshes(rr, rec, tracker.arm, "world/truth", TRUTH_COLOUR)

    def write(self, frame: int, stamp_ns: int, image, T_world_camera, step) -> None:
        rr, rec = self.rr, self.rec
        rec.set_time("frame", sequence=int(frame))
        _log_pose(rr, rec, "world/camera", T_world_camera)
        rec.log("world/camera/image", rr.Image(np.ascontiguousarray(image)))
        for name, state, contour in zip(self.names, step["states"], step["contours"]):
            pts = np.asarray(contour, np.float32).reshape(-1, 2)
            rec.log(f"world/camera/image/contours/{name}",
                    rr.Points2D(pts, colors=STATE_COLOURS.get(state, (255, 255, 255)), radii=1.0))
        rec.log("edges", rr.Image(self.edges.process(image)["edges"]))
        for k, name in enumerate(self.names):
            _log_pose(rr, rec, f"world/estimate/{name}", step["poses"][k])
            rec.log(f"scores/{name}", rr.Scalars(float(step["scores"][k])))
            rec.log(f"inliers/{name}", rr.Scalars(float(step["inliers"][k])))
            if self.ground_truth is not None and frame < len(self.ground_truth[name]):
                _log_pose(rr, rec, f"world/truth/{name}", self.ground_truth[name][frame])
        for stage, ms in step["timings"].items():
            rec.log(f"timings/{stage[:-3] if stage.endswith('_ms') else stage}", rr.Scalars(float(ms)))

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()


def log_evaluation(seq, poses, states=None, spawn: bool = False, save: str | None = None) -> None:
    """Estimate and ground truth of a sequence side by side over time: both meshes at every frame,
    the camera with its image, each link's translation error (mm) as a time series and its state
    as a text log. poses: dict link -> (frames, 4, 4); states: optional dict link -> (frames,)."""
    if seq.ground_truth is None:
        raise ValueError(f"{seq.dir}: no ground truth to show beside the estimate")
    rr, rec = _start("linktrack eval", spawn, save)
    cam = seq.camera
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("world/camera", rr.Pinhole(image_from_camera=np.asarray(cam.K, float), width=cam.width,
                                       height=cam.height, camera_xyz=rr.ViewCoordinates.RDF), static=True)
    _log_meshes(rr, rec, seq.arm, "world/estimate", ESTIMATE_COLOUR)
    _log_meshes(rr, rec, seq.arm, "world/truth", TRUTH_COLOUR)
    gt = seq.ground_truth
    names = seq.arm.link_names
    for i in range(len(next(iter(poses.values())))):
        rec.set_time("frame", sequence=i)
        _log_pose(rr, rec, "world/camera", seq.camera_poses[i])
        try:
            rec.log("world/camera/image", rr.Image(seq.image(i)))
        except (_core.Error, FileNotFoundError):
            pass  # an unreadable image: the poses are still shown
        for name in names:
            _log_pose(rr, rec, f"world/truth/{name}", gt[name][i])
            if np.all(np.isfinite(poses[name][i])):  # NaN: no estimate at this frame
                _log_pose(rr, rec, f"world/estimate/{name}", poses[name][i])
                err = float(np.linalg.norm(poses[name][i][:3, 3] - gt[name][i][:3, 3]))
                rec.log(f"translation_error_mm/{name}", rr.Scalars(1000.0 * err))
            if states is not None:
                rec.log(f"state/{name}", rr.TextLog(str(states[name][i])))
    rec.flush()
    rec.disconnect()
