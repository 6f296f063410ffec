"""``linktrack bench soak``: a long run, to show that nothing grows over it.

The sequence's frames (and their camera poses) are fed to one tracker again
and again, in a loop, for --frames frames; the tracker is reset only at the
start, so each wrap of the loop is a jump it must re-acquire from. Every
--sample-every frames the process's resident memory (VmRSS of
/proc/self/status, and RssAnon, its anonymous part), open file descriptors
and threads are sampled. Reported:
the per-frame latency (the tracker's total_ms and the wall time of step())
as the medians of the first and the last --window frames, and the memory at
the end of the first window (after warm-up) and at the end, with the growth
between them. The engine keeps no count of its Vulkan objects; on lavapipe
they live in the process's memory, so they show in the resident memory.

Python API: :func:`soak` returns the figures as a dict.
"""
from __future__ import annotations

import os
import time

import numpy as np

from .. import _core


def process_sample() -> dict:
    """Resident memory (MiB; all, and its anonymous part, which a leak grows while mapped files come and go),
    open file descriptors and threads of this process, from /proc."""
    kb = {"VmRSS": float("nan"), "RssAnon": float("nan")}
    threads = 0
    with open("/proc/self/status") as f:
        for line in f:
            key = line.split(":", 1)[0]
            if key in kb:
                kb[key] = float(line.split()[1])
            elif key == "Threads":
                threads = int(line.split()[1])
    return {"rss_mib": kb["VmRSS"] / 1024.0, "anon_mib": kb["RssAnon"] / 1024.0,
            "fds": len(os.listdir("/proc/self/fd")), "threads": threads}


def soak(path: str, frames: int = 20000, window: int = 500, sample_every: int = 100, config=None,
         progress=None) -> dict:
    """Tracks `frames` frames of the sequence at `path` looped; returns the figures (see the module doc).

    progress: an optional callable(frames_done) called at every sample.
    """
    if window < 1 or 2 * window > frames:
        raise _core.Error(f"soak: --window {window} must be at least 1 and at most half of --frames {frames}")
    seq = _core.Sequence.open(os.fspath(path))
    n = seq.frames
    images = []
    for i in range(n):  # decoded once, so the loop times the tracker and not the image decoder
        try:
            images.append(seq.image(i))
        except (_core.Error, FileNotFoundError):
            images.append(np.zeros((seq.camera.height, seq.camera.width, 3), np.uint8))
    cam_poses = seq.camera_poses
    tracker = _core.Tracker(seq.arm, seq.camera, config)
    tracker.reset(seq.initial_poses, 0, seq.fps)
    total_ms = np.empty(frames)
    wall_ms = np.empty(frames)
    samples = []
    t_start = time.perf_counter()
    for k in range(frames):
        i = k % n
        t0 = time.perf_counter()
        step = tracker.step(images[i], cam_poses[i])
        wall_ms[k] = (time.perf_counter() - t0) * 1e3
        total_ms[k] = step["timings"]["total_ms"]
        if (k + 1) % sample_every == 0 or k + 1 == frames or k + 1 == window:
            samples.append({"frame": k + 1, **process_sample()})
            if progress is not None:
                progress(k + 1)
    elapsed = time.perf_counter() - t_start
    warm = next(s for s in samples if s["frame"] >= window)
    end = samples[-1]
    first, last = slice(0, window), slice(frames - window, frames)

    def growth_pct(a, b):
        return 100.0 * (b - a) / a if a > 0 else float("nan")

    r = {
        "sequence": seq.dir, "device": tracker.device_name, "frames": frames, "sequence_frames": n,
        "window": window, "elapsed_s": elapsed,
        "total_ms": {"first": float(np.median(total_ms[first])), "last": float(np.median(total_ms[last]))},
        "wall_ms": {"first": float(np.median(wall_ms[first])), "last": float(np.median(wall_ms[last]))},
        "rss_mib": {"warm": warm["rss_mib"], "end": end["rss_mib"], "max": max(s["rss_mib"] for s in samples)},
        "anon_mib": {"warm": warm["anon_mib"], "end": end["anon_mib"], "growth": end["anon_mib"] - warm["anon_mib"]},
        "fds": {"warm": warm["fds"], "end": end["fds"]},
        "threads": {"warm": warm["threads"], "end": end["threads"]},
        "samples": samples,
    }
    r["total_ms"]["growth_pct"] = growth_pct(r["total_ms"]["first"], r["total_ms"]["last"])
    r["wall_ms"]["growth_pct"] = growth_pct(r["wall_ms"]["first"], r["wall_ms"]["last"])
    r["rss_mib"]["growth"] = end["rss_mib"] - warm["rss_mib"]
    r["rss_mib"]["growth_per_1000_frames"] = r["rss_mib"]["growth"] / max(1, frames - warm["frame"]) * 1000
    return r


def format_soak(r: dict) -> str:
    w = r["window"]
    t, wl, m = r["total_ms"], r["wall_ms"], r["rss_mib"]
    return "\n".join([
        f"soak: {r['frames']} frames ({r['sequence']}, {r['sequence_frames']} frames looped) on {r['device']}, "
        f"{r['elapsed_s']:.0f} s",
        f"  latency, tracker total (median of the first / last {w} frames): {t['first']:.2f} / {t['last']:.2f} ms "
        f"({t['growth_pct']:+.1f} %)",
        f"  latency, step() wall time (same windows): {wl['first']:.2f} / {wl['last']:.2f} ms "
        f"({wl['growth_pct']:+.1f} %)",
        f"  resident memory after frame {w} / at the end: {m['warm']:.1f} / {m['end']:.1f} MiB "
        f"(growth {m['growth']:+.1f} MiB, {m['growth_per_1000_frames']:+.3f} MiB per 1000 frames; max {m['max']:.1f})",
        f"  of it anonymous (heap, lavapipe's buffers): {r['anon_mib']['warm']:.1f} / {r['anon_mib']['end']:.1f} MiB "
        f"(growth {r['anon_mib']['growth']:+.1f} MiB)",
        f"  open file descriptors {r['fds']['warm']} / {r['fds']['end']}, threads {r['threads']['warm']} / "
        f"{r['threads']['end']}",
        "  Vulkan objects: not counted by the engine (on lavapipe they are part of the resident memory)",
    ])
