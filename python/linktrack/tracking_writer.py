"""The tracking output, written a frame at a time.

    with TrackingWriter(out_dir, link_names, fps, config_json) as w:
        for frame, step in ...:
            w.add(frame, step)      # step: the dict of Tracker.step

Every file gets its rows as soon as the frame is tracked, each file's rows
of one frame in one write() call on an unbuffered file, so a run that stops
(Ctrl-C, a crash, kill -9) leaves a valid tracking output of the frames done
with no torn row. The files (the shared format's tracking output plus
extras): one TUM file per link ``<link>.txt`` (T_world_link), ``status.csv``
(frame, link, state, score, inliers), ``rig.csv`` (the suggested ring angle
and pitch per frame), ``timings.csv`` (per-stage milliseconds per frame),
``config.json`` (the configuration used, written at the start) and, for an
arm with joints (a URDF arm), ``joints.csv`` (``frame,<joint name>,...``:
the estimated position of every moving joint).

A further per-frame file is one more `_table(name, header, rows)` in
__init__, with `rows(frame, step)` returning that frame's lines.
"""
from __future__ import annotations

import os

from . import _core

STAGES = ("edges_ms", "predict_ms", "match_ms", "align_ms", "reacquire_ms", "fill_ms", "refine_ms", "total_ms",
          "engine_upload_ms", "engine_dispatch_ms", "engine_readback_ms")
EXTRA_FILES = ("status.csv", "rig.csv", "timings.csv", "config.json")


def output_files(link_names, joint_names=()) -> list[str]:
    """The names of the files a run with these links (and moving joints) writes."""
    return [f"{n}.txt" for n in link_names] + list(EXTRA_FILES) + (["joints.csv"] if len(joint_names) else [])


class _RowFile:
    """A file written in whole lines: each add() is one write() system call of complete lines."""

    def __init__(self, path: str, header: str):
        self.path = path
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_CLOEXEC, 0o644)
        self.add(header)

    def add(self, text: str) -> None:
        data = text.encode()
        while data:  # a regular file takes it in one call; a short write is finished, not dropped
            n = os.write(self._fd, data)
            data = data[n:]

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


class TrackingWriter:
    def __init__(self, out_dir: str, link_names, fps: float, config_json: str, joint_names=()):
        self.out_dir = out_dir
        self.link_names = list(link_names)
        self.fps = float(fps)
        self.frames = 0  # frames written to every file
        self._tables: list[tuple[_RowFile, object]] = []
        os.makedirs(out_dir, exist_ok=True)
        try:
            config = _RowFile(os.path.join(out_dir, "config.json"), config_json + "\n")
            config.close()
            for k, name in enumerate(self.link_names):
                self._table(f"{name}.txt", f"# linktrack estimate T_world_{name}\n# timestamp tx ty tz qx qy qz qw\n",
                            lambda frame, step, k=k: _core.tum_row(frame, step["poses"][k], self.fps))
            self._table("status.csv", "frame,link,state,score,inliers\n", self._status_rows)
            self._table("rig.csv", "frame,ring_angle_deg,pitch_deg,in_view_fraction\n", _rig_row)
            self._table("timings.csv", "frame," + ",".join(STAGES) + "\n",
                        lambda frame, step: f"{frame}," + ",".join(f"{step['timings'][s]:.3f}" for s in STAGES) + "\n")
            if len(joint_names):
                self._table("joints.csv", "frame," + ",".join(joint_names) + "\n",
                            lambda frame, step: f"{frame}," + ",".join(f"{float(v):.9f}" for v in step["joints"]) + "\n")
        except BaseException:
            self.close()
            raise

    def _table(self, name: str, header: str, rows) -> None:
        self._tables.append((_RowFile(os.path.join(self.out_dir, name), header), rows))

    def _status_rows(self, frame: int, step: dict) -> str:
        return "".join(f"{frame},{n},{step['states'][k]},{float(step['scores'][k]):.4f},{int(step['inliers'][k])}\n"
                       for k, n in enumerate(self.link_names))

    def add(self, frame: int, step: dict) -> None:
        """One frame's rows in every file. The rows are formatted first, so a bad step writes nothing."""
        rows = [r(frame, step) for _, r in self._tables]
        for (f, _), text in zip(self._tables, rows):
            f.add(text)
        self.frames += 1

    def close(self) -> None:
        for f, _ in self._tables:
            f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _rig_row(frame: int, step: dict) -> str:
    r = step["rig"]
    return f"{frame},{r['ring_angle_deg']:.3f},{r['pitch_deg']:.3f},{r['in_view_fraction']:.3f}\n"
