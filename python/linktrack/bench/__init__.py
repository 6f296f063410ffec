"""``linktrack bench``: the benchmarks behind the speed claims.

``linktrack bench engine`` scores one frame's templates -- every link at
N = (2A+1)(2B+1) viewpoint hypotheses around its true (or initial) pose,
against the distance image of that frame's real edges -- first checking that
the Vulkan device and the C++ reference agree (the budget of
tests/cpp/engine_test.cpp), then timing the device, the reference on one
thread and on all threads.

``linktrack bench track`` runs the tracker over a sequence a few times and
reports the per-frame latency split by stage, frames per second and the
accuracy of the last run.

``linktrack bench accuracy`` tracks a set of generated sequences (the
scenarios of the evaluation, another arm model among them, at seeds nobody
tuned to) and reports each one's in-view success and their mean with its
standard error: one sequence is too few to compare two configurations by,
as a tracker's failures come in runs.

Both default to the shared sample (``../shared/data/sample-snake8``, found as
``linktrack demo`` finds it); without it they generate a synthetic sequence
(:func:`linktrack.synth.generate`: an arm from
:func:`linktrack.make_snake_arm`, the rig camera) in a temporary folder and
say so. Python API: :func:`bench_engine` and :func:`bench_track` return the
figures as dicts; the commands print them.
"""
from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import time

import numpy as np

from .. import _core
from ..tracking_writer import STAGES
from ..viewgrid import grid_ab, grid_index, grid_size

ENGINE_SPLIT = ("upload_ms", "dispatch_ms", "readback_ms")
# The tracker's stages (tracking.STAGES, the timings.csv columns), the total last.
TRACK_STAGES = tuple(s for s in STAGES if s != "total_ms") + ("total_ms",)
# Device vs reference, as tests/cpp/engine_test.cpp: samples and inliers may
# differ on rounding boundaries in at most this fraction of the samples.
AGREEMENT_BUDGET = 1e-3


# --------------------------------------------------------------------------
# Machine and inputs

def machine() -> dict:
    """CPU model, core count and load average of this machine."""
    model = "unknown CPU"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        load = os.getloadavg()
    except OSError:
        load = (float("nan"),) * 3
    return {"cpu": model, "cores": os.cpu_count() or 1, "load": load}


def _machine_line(m: dict) -> str:
    return (f"machine: {m['cpu']}, {m['cores']} cores, load average {m['load'][0]:.2f} {m['load'][1]:.2f} "
            f"{m['load'][2]:.2f} (1/5/15 min; figures are noisy under load)")


def find_shared_sample() -> str | None:
    """The shared sample sequence (../shared/data/sample-snake8 beside the checkout), or None."""
    here = os.path.dirname(os.path.abspath(__file__))
    for base in (os.getcwd(), here):
        for up in range(5):
            cand = os.path.join(base, *([".."] * up), "..", "shared", "data", "sample-snake8")
            if os.path.isfile(os.path.join(cand, "sequence.json")):
                return os.path.normpath(cand)
    return None


@contextlib.contextmanager
def sequence_source(path: str | None, frames: int):
    """Yields (sequence path, description): `path`, else the shared sample, else a synthetic
    sequence of `frames` frames generated into a temporary folder (removed afterwards)."""
    if path:
        yield os.fspath(path), "given"
        return
    sample = find_shared_sample()
    if sample is not None:
        yield sample, "the shared sample"
        return
    from .. import synth
    tmp = tempfile.mkdtemp(prefix="linktrack-bench-")
    try:
        seq_dir = os.path.join(tmp, "seq")
        synth.generate(seq_dir, frames=max(1, int(frames)), seed=1, progress=False)
        yield seq_dir, ("generated (no shared sample): a make_snake_arm 8-link arm, rig camera, "
                        f"{frames} rendered frames in a temporary folder")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _stats(values) -> dict:
    v = np.asarray(values, float)
    return {"median": float(np.median(v)), "min": float(v.min()), "p90": float(np.percentile(v, 90))}


def _mean_stderr(values) -> tuple[float | None, float | None]:
    """Mean and its standard error (None where there are too few values)."""
    v = np.asarray(values, float)
    return (float(v.mean()) if v.size else None,
            float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else None)


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f}%"


def _config_dict(config: str | None = None) -> dict:
    return json.loads(_core.check_tracker_config(config) if config else _core.default_tracker_config())


# --------------------------------------------------------------------------
# linktrack bench engine

EDGE_KEYS = ("blur_sigma", "canny_low", "canny_high", "min_segment_px", "max_distance_px", "min_contrast")


def _edge_extractor(camera, params: dict):
    """linktrack.EdgeExtractor with the tracker's edge parameters (those its constructor takes)."""
    try:
        return _core.EdgeExtractor(camera, **params)
    except TypeError:  # a configuration key the Python constructor does not take
        return _core.EdgeExtractor(camera, **{k: v for k, v in params.items() if k in EDGE_KEYS})


def engine_scene(seq_path: str, frame: int = 0, A: int = 7, B: int = 7, delta_deg: float = 1.0) -> dict:
    """One frame's inputs to the engine: the pinhole camera, the distance image of the frame's
    edges (the tracker's edge parameters) and hypotheses (n_links, N, 4, 4) T_cam_link on the
    viewpoint grid around each link's true pose (its initial pose without ground truth)."""
    from ..templates_export import link_pivot
    seq = _core.Sequence.open(seq_path)
    if not 0 <= frame < seq.frames:
        raise ValueError(f"{seq.dir}: frame {frame} is outside the sequence (0..{seq.frames - 1})")
    cfg = _config_dict()
    extractor = _edge_extractor(seq.camera, cfg["edges"])
    edges = extractor.process(seq.image(frame))
    if not edges["ok"]:
        raise ValueError(f"{seq.image_path(frame)}: no usable edges ({edges['problem']})")
    gt = seq.ground_truth
    if gt is not None:
        T_world_link, centre = [gt[n][frame] for n in seq.arm.link_names], "ground-truth poses"
    else:
        T_world_link = [seq.initial_poses[n] for n in seq.arm.link_names]
        centre = "initial poses" + ("" if frame == 0 else " (no ground truth: frame 0's poses)")
    T_cam_world = np.linalg.inv(seq.camera_poses[frame])
    hyps = np.stack([
        _core.viewpoint_hypotheses(T_cam_world @ T, link_pivot(link, "centre"), A, B, delta_deg)
        for link, T in zip(seq.arm.links, T_world_link)])
    return {"sequence": seq, "camera": extractor.pinhole, "distance": edges["distance"], "hypotheses": hyps,
            "centre": centre, "engine_params": engine_params(cfg), "edge_pixels": edges["edge_pixels"]}


def engine_params(cfg: dict) -> dict:
    """The template engine's keyword arguments from a tracker configuration (its engine group, less the
    tracker's own switch, and the shared inlier distance)."""
    params = {k: v for k, v in cfg["engine"].items() if k != "occlusion"}
    params["inlier_px"] = cfg["inlier_px"]
    return params


def coarse_indices(A: int, B: int) -> list[int]:
    """The coarse points of a (2A+1)(2B+1) viewpoint grid: every second a and b (0 among them)."""
    return [grid_index(a, b, A, B) for a in range(-A, A + 1) for b in range(-B, B + 1) if a % 2 == 0 and b % 2 == 0]


def coarse_to_fine(engine, distance, grid: np.ndarray, A: int, B: int, keep: int = 5,
                   min_inliers: int = 15) -> tuple[np.ndarray, int, float]:
    """A search that visits fewer templates: each link's coarse points, then the 3x3 around each
    of its `keep` best coarse points (two engine calls; coarse points with fewer than
    min_inliers inliers rank last, as they cannot win). grid: (n_links, (2A+1)(2B+1), 4, 4).
    Returns the best index into the full grid per link (-1: none with min_inliers), templates
    scored per link, and the engine's time (ms) of both calls."""
    coarse, ab = coarse_indices(A, B), grid_ab(A, B)
    r1 = engine.score(distance, grid[:, coarse])
    n_fine = 9 * keep

    fine = []
    for l in range(grid.shape[0]):
        n = len(coarse)
        order = np.lexsort((r1["score"][l, :n], r1["inliers"][l, :n] < min_inliers))[:keep]
        near = set()
        for c in order:
            a0, b0 = ab[coarse[c]]
            near |= {grid_index(a0 + da, b0 + db, A, B) for da in (-1, 0, 1) for db in (-1, 0, 1)
                     if -A <= a0 + da <= A and -B <= b0 + db <= B}
        near = sorted(near)  # ties go to the lowest index, as in the full pass
        fine.append(near + [near[-1]] * (n_fine - len(near)))  # one N for all links: pad with a repeat
    fine = np.array(fine)
    r2 = engine.score(distance, grid[np.arange(grid.shape[0])[:, None], fine])
    best = np.array([fine[l, b] if b >= 0 else -1 for l, b in enumerate(r2["best"])], np.int32)
    return best, len(coarse) + n_fine, r1["timings"]["total_ms"] + r2["timings"]["total_ms"]


def coarse_to_fine_check(engine, seq, extractor, A: int, B: int, delta_deg: float, min_inliers: int,
                         max_frames: int = 24) -> dict:
    """How often coarse_to_fine() finds the full pass's best template: on up to max_frames frames
    of the sequence, each link's grid centred on the previous frame's true pose."""
    from ..templates_export import link_pivot
    frames = [int(f) for f in np.unique(np.linspace(1, seq.frames - 1, max_frames).astype(int))] if seq.frames > 1 else []
    gt = seq.ground_truth
    hits = cases = 0
    for f in frames if gt is not None else []:
        edges = extractor.process(seq.image(f))
        if not edges["ok"]:
            continue
        T_cam_world = np.linalg.inv(seq.camera_poses[f])
        grid = np.stack([_core.viewpoint_hypotheses(T_cam_world @ gt[n][f - 1], link_pivot(link, "centre"), A, B,
                                                    delta_deg)
                         for n, link in zip(seq.arm.link_names, seq.arm.links)])
        full = engine.score(edges["distance"], grid)["best"]
        fast, _, _ = coarse_to_fine(engine, edges["distance"], grid, A, B, min_inliers=min_inliers)
        for a, b in zip(full, fast):
            if a >= 0:
                cases += 1
                hits += int(a == b)
    return {"frames": frames if gt is not None else [], "cases": cases, "hits": hits}


def agreement(ref: dict, dev: dict) -> dict:
    """Device result against the reference's: differing samples and inliers (sums of absolute
    count differences), templates with equal counts whose mean distance is off by > 1e-3 px,
    links whose best template differs; ok when within the engine test's budget."""
    total = int(ref["samples"].sum())
    same = (ref["samples"] == dev["samples"]) & (ref["inliers"] == dev["inliers"])
    r = {
        "total_samples": total,
        "diff_samples": int(np.abs(ref["samples"] - dev["samples"]).sum()),
        "diff_inliers": int(np.abs(ref["inliers"] - dev["inliers"]).sum()),
        "compared": int(same.sum()),
        "bad_mean": int((np.abs(ref["mean_distance"] - dev["mean_distance"]) > 1e-3)[same].sum()),
        "best_diff": int((ref["best"] != dev["best"]).sum()),
        "links": int(len(ref["best"])),
    }
    r["ok"] = (r["diff_samples"] <= AGREEMENT_BUDGET * total and r["diff_inliers"] <= AGREEMENT_BUDGET * total
               and r["bad_mean"] <= AGREEMENT_BUDGET * r["compared"] and r["best_diff"] <= 1)
    return r


def _time_engines(engines: dict, distance, hyps, runs: int, warmup: int) -> dict:
    """Times each engine's score() on the same inputs. The runs are interleaved (one call of
    each engine per round) so that a change of the machine's load hits every path alike."""
    for engine in engines.values():
        for _ in range(warmup):
            engine.score(distance, hyps)
    wall = {k: [] for k in engines}
    split = {k: {s: [] for s in ENGINE_SPLIT + ("total_ms",)} for k in engines}
    last = {}
    for _ in range(runs):
        for label, engine in engines.items():
            t0 = time.perf_counter()
            last[label] = engine.score(distance, hyps)
            wall[label].append(1e3 * (time.perf_counter() - t0))
            for s in split[label]:
                split[label][s].append(last[label]["timings"][s])
    L, N = hyps.shape[:2]
    rows = {}
    for label in engines:
        total = _stats(split[label]["total_ms"])
        samples = int(last[label]["samples"].sum())
        sec = total["median"] / 1e3
        rows[label] = {
            "ms": total,                      # the engine's own time per frame (C++ clock)
            "wall_ms": _stats(wall[label]),   # the same call seen from Python (bindings included)
            "split_ms": {s: float(np.median(split[label][s])) for s in ENGINE_SPLIT},
            "templates": L * N,
            "samples": samples,
            "templates_per_s": L * N / sec if sec > 0 else float("inf"),
            "samples_per_s": samples / sec if sec > 0 else float("inf"),
        }
    return rows


def bench_engine(sequence: str | None = None, frame: int = 0, A: int = 7, B: int = 7, delta_deg: float = 1.0,
                 runs: int = 20, warmup: int = 3, threads: int = 0, devices: str = "all",
                 device: str = "") -> dict:
    """Checks, then times, the template engine on one frame (see the module doc).

    devices: 'all' (Vulkan, C++ reference on 1 and on `threads` threads), 'cpu' (the
    reference only) or 'vulkan' (the device only; the reference still runs once for the
    check). threads: 0 = all cores. Returns a dict: source, machine, scene figures,
    agreement (None without a device), rows (label -> figures of :func:`_time_engines`),
    ratio (device / 1-thread reference median, None when either is missing).
    """
    if devices not in ("all", "cpu", "vulkan"):
        raise ValueError(f"--devices must be all, cpu or vulkan, got {devices!r}")
    if runs < 1 or warmup < 0 or A < 0 or B < 0 or not delta_deg > 0:
        raise ValueError("runs must be at least 1, warmup, A and B at least 0, delta_deg positive")
    out = {"machine": machine(), "rows": {}, "agreement": None, "ratio": None, "problems": []}
    with sequence_source(sequence, frame + 1) as (path, source):
        sc = engine_scene(path, frame, A, B, delta_deg)
        seq, cam, dist, hyps = sc["sequence"], sc["camera"], sc["distance"], sc["hypotheses"]
        params = dict(sc["engine_params"])
        params.pop("threads", None)
        out.update(source=source, sequence=seq.dir, frame=frame, width=cam.width, height=cam.height,
                   links=int(hyps.shape[0]), hypotheses=int(hyps.shape[1]), grid=(A, B, delta_deg),
                   centre=sc["centre"], edge_pixels=sc["edge_pixels"], engine_params=params)
        n_threads = threads if threads > 0 else out["machine"]["cores"]
        ref1 = _core.TemplateEngine(seq.arm, cam, device="cpu", threads=1, **params)
        refn = _core.TemplateEngine(seq.arm, cam, device="cpu", threads=n_threads, **params) if n_threads > 1 else None
        dev = None
        if devices in ("all", "vulkan"):
            try:
                dev = _core.TemplateEngine(seq.arm, cam, device=device or None, **params)
            except _core.DeviceError as e:
                if devices == "vulkan":
                    raise
                out["problems"].append(f"no Vulkan device ({e}): the device is left out")
        out["device"] = dev.device_name if dev is not None else None

        # Check before timing: the device against the reference, the threads against one thread.
        r1 = ref1.score(dist, hyps)
        if dev is not None:
            out["agreement"] = agreement(r1, dev.score(dist, hyps))
            if not out["agreement"]["ok"]:
                return out  # no timings of a wrong result
        if refn is not None:
            rn = refn.score(dist, hyps)
            out["threads_identical"] = all(np.array_equal(r1[k], rn[k])
                                           for k in ("samples", "inliers", "mean_distance", "score", "best"))

        engines = {}
        dev_label = "vulkan: " + (dev.device_name.split(" (")[0] if dev is not None else "")
        if dev is not None:
            engines[dev_label] = dev
        if devices in ("all", "cpu"):
            engines["cpu reference, 1 thread"] = ref1
            if refn is not None:
                engines[f"cpu reference, {n_threads} threads"] = refn
        out["rows"] = _time_engines(engines, dist, hyps, runs, warmup)
        if dev is not None and devices == "all":
            out["ratio"] = out["rows"][dev_label]["ms"]["median"] / out["rows"]["cpu reference, 1 thread"]["ms"]["median"]
        # On top: the coarse-to-fine search, timed on the same frame and checked against the full pass.
        fastest = dev if dev is not None else ref1
        label = dev_label if dev is not None else "cpu reference, 1 thread"
        if A >= 1 and B >= 1:
            ms = []
            for i in range(warmup + runs):
                _, per_link, t = coarse_to_fine(fastest, dist, hyps, A, B, min_inliers=params["min_inliers"])
                if i >= warmup:
                    ms.append(t)
            check = coarse_to_fine_check(fastest, seq, _edge_extractor(seq.camera, _config_dict()["edges"]),
                                         A, B, delta_deg, params["min_inliers"])
            out["coarse_to_fine"] = {"path": label, "ms": _stats(ms), "templates_per_link": per_link,
                                     "full_ms": out["rows"][label]["ms"]["median"], **check}
    return out


def _si(x: float) -> str:
    for unit, f in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if abs(x) >= f:
            return f"{x / f:.2f} {unit}"
    return f"{x:.0f} "


def format_engine(r: dict, runs: int, warmup: int) -> str:
    A, B, delta = r["grid"]
    lines = [
        f"sequence: {r['sequence']} ({r['source']}), frame {r['frame']}, {r['width']}x{r['height']}, "
        f"{r['edge_pixels']} edge pixels",
        f"hypotheses: {r['links']} links x N = (2*{A}+1)(2*{B}+1) = {r['hypotheses']} around the {r['centre']}, "
        f"grid step {delta:g} deg; {r['links'] * r['hypotheses']} templates per frame",
        f"engine parameters (the tracker's defaults): " + ", ".join(f"{k} {v:g}" for k, v in r["engine_params"].items()),
        f"device: {r['device'] or 'none'}",
        _machine_line(r["machine"]),
    ]
    lines += [f"note: {p}" for p in r["problems"]]
    if r["device"] and "llvmpipe" in r["device"]:
        lines.append("note: llvmpipe is Mesa's CPU Vulkan driver (lavapipe): the device path runs on these same cores")
    a = r["agreement"]
    if a is None:
        lines.append("agreement: not checked (no device run)")
    else:
        t = max(a["total_samples"], 1)
        lines.append(
            f"agreement, device vs C++ reference: samples differ by {a['diff_samples']} and inliers by "
            f"{a['diff_inliers']} of {a['total_samples']} samples ({100 * a['diff_samples'] / t:.4f}% / "
            f"{100 * a['diff_inliers'] / t:.4f}%, budget {100 * AGREEMENT_BUDGET:.1f}%); mean distance off by "
            f"> 1e-3 px in {a['bad_mean']} of {a['compared']} templates with equal counts; best template "
            f"differs for {a['best_diff']} of {a['links']} links (budget 1): {'OK' if a['ok'] else 'FAILED'}")
        if not a["ok"]:
            lines.append("the device disagrees with the reference beyond the budget: nothing was timed")
            return "\n".join(lines)
    if "threads_identical" in r:
        lines.append("C++ reference on several threads vs one thread: "
                     + ("identical" if r["threads_identical"] else "DIFFERENT (a threading bug)"))
    lines.append(f"timings: {runs} interleaved runs per path after {warmup} warm-up runs; ms per frame on the "
                 "engine's clock (python: the same call seen from Python, bindings included)")
    head = (f"{'path':<34}{'median':>8}{'min':>8}{'p90':>8}{'python':>8}{'templ/s':>11}{'samples/s':>11}"
            f"{'upload':>8}{'dispatch':>9}{'readback':>9}")
    lines += [head, "-" * len(head)]
    for label, row in r["rows"].items():
        ms, s = row["ms"], row["split_ms"]
        lines.append(f"{label[:33]:<34}{ms['median']:8.2f}{ms['min']:8.2f}{ms['p90']:8.2f}"
                     f"{row['wall_ms']['median']:8.2f}{_si(row['templates_per_s']):>11}"
                     f"{_si(row['samples_per_s']):>11}{s['upload_ms']:8.2f}{s['dispatch_ms']:9.2f}"
                     f"{s['readback_ms']:9.2f}")
    if r["rows"]:
        any_row = next(iter(r["rows"].values()))
        lines.append(f"per frame: {any_row['templates']} templates, {any_row['samples']} samples scored")
    if r["ratio"] is not None:
        lines.append(f"device / cpu 1-thread time ratio (medians, same run): {r['ratio']:.3f} "
                     f"(the device runs at {1 / r['ratio']:.2f}x the speed of one CPU thread)")
    c = r.get("coarse_to_fine")
    if c:
        found = (f"finds the full pass's best template in {100 * c['hits'] / c['cases']:.1f}% of {c['cases']} "
                 f"link-frames ({len(c['frames'])} frames, grids centred on the previous frame's true poses)"
                 if c["cases"] else "not checked (no ground truth or a single frame)")
        lines.append(f"coarse-to-fine on {c['path']} (every second grid point, then the 3x3 around each link's "
                     f"5 best): up to {c['templates_per_link']} of {r['hypotheses']} templates per link, "
                     f"{c['ms']['median']:.2f} ms median ({c['ms']['min']:.2f} min) against {c['full_ms']:.2f} ms "
                     f"for the full pass; {found}")
    return "\n".join(lines)


# --------------------------------------------------------------------------
# linktrack bench track

def bench_track(sequence: str | None = None, config: str | None = None, runs: int = 3, frames: int | None = None,
                device: str | None = None, synth_frames: int = 30, baseline: str | None = None) -> dict:
    """Runs the tracker over the sequence `runs` times (the first `frames` frames).

    config: a JSON file (or text); device overrides its device. Returns a dict: source,
    sequence, device, frames, runs, stages (stage -> median / p90 ms over every frame of
    every run), fps (frames per second over all runs, image reading included), elapsed_s,
    accuracy (the last run's evaluation figures, None without ground truth).

    baseline: a second configuration ('defaults' or a file), run in turn with the first
    (A B, B A, A B, ...) so both see the same load; adds "baseline" (its stages) and
    "paired": per stage, the median over frames of A's time over B's on the same frame
    of the same round.
    """
    from ..evaluation import evaluate
    from ..tracking import track_sequence
    if runs < 1:
        raise ValueError(f"--runs must be at least 1, got {runs}")
    cfg = _config_dict(config)
    base_cfg = None if baseline is None else _config_dict(None if baseline == "defaults" else baseline)
    if device is not None:
        cfg["device"] = device
        if base_cfg is not None:
            base_cfg["device"] = device
    out = {"machine": machine(), "runs": runs}
    with sequence_source(sequence, frames or synth_frames) as (path, source):
        seq = _core.Sequence.open(path)
        n = seq.frames if frames is None else min(int(frames), seq.frames)
        if n < 1:
            raise ValueError(f"--frames must be at least 1, got {frames}")
        timings, elapsed, res = [], [], None
        base_timings = []
        tmp = tempfile.mkdtemp(prefix="linktrack-bench-track-")
        try:
            def run_baseline():
                base_timings.extend(track_sequence(path, config=json.dumps(base_cfg), frames=(0, n), quiet=True)["timings"])

            for k in range(runs):
                if base_cfg is not None and k % 2:  # B first every second round: neither gains by going first
                    run_baseline()
                res = track_sequence(path, out_dir=tmp, config=json.dumps(cfg), frames=(0, n), quiet=True, overwrite=True)
                timings += res["timings"]
                elapsed.append(res["elapsed_s"])
                if base_cfg is not None and not k % 2:
                    run_baseline()
            accuracy = None
            if seq.ground_truth is not None:
                ev = evaluate(seq, tmp, predicted_frames_only=True)
                o = ev["overall"]
                accuracy = {"in_view": {k: o[k] for k in ("n", "success", "t_median_mm", "add_median_mm")},
                            "all": {k: o["all"][k] for k in ("n", "success", "t_median_mm", "add_median_mm")},
                            "tip_link": ev["tip_link"], "tip_median_mm": o["all"]["tip_median_mm"]}
            states = np.concatenate([np.asarray(v) for v in res["states"].values()])
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        grid = cfg["grid"]
        out.update(source=source, sequence=seq.dir, device=res["device"], frames=n, links=seq.arm.num_links,
                   width=seq.camera.width, height=seq.camera.height,
                   hypotheses=grid_size(grid["A"], grid["B"]), config=config or "defaults",
                   stages={s: _stats([t[s] for t in timings]) for s in TRACK_STAGES},
                   fps=n * runs / sum(elapsed), elapsed_s=sum(elapsed), accuracy=accuracy,
                   states={s: float(np.mean(states == s)) for s in ("tracked", "filled", "lost")})
        if base_cfg is not None:
            out["baseline"] = {"config": baseline, "stages": {s: _stats([t[s] for t in base_timings]) for s in TRACK_STAGES}}
            out["paired"] = {}
            for s in TRACK_STAGES:
                a = np.array([t[s] for t in timings]), np.array([t[s] for t in base_timings])
                both = (a[0] > 0) & (a[1] > 0)
                out["paired"][s] = {"median_ratio": float(np.median(a[0][both] / a[1][both])) if both.any() else None}
    return out


def _stage_label(stage: str) -> str:
    """'match_ms' -> 'match', 'engine_upload_ms' -> '  engine upload' (indented under the stages)."""
    return stage[:-3].replace("engine_", "  engine ") if stage.startswith("engine_") else stage[:-3]


def format_track(r: dict) -> str:
    lines = [
        f"sequence: {r['sequence']} ({r['source']}), {r['frames']} frames x {r['runs']} runs, "
        f"{r['links']} links, {r['width']}x{r['height']}",
        f"config: {r['config']}; device: {r['device']}; {r['hypotheses']} hypotheses per link per frame",
        _machine_line(r["machine"]),
        f"per-frame latency by stage (ms over {r['frames'] * r['runs']} frames of all runs):",
        f"  {'stage':<18}{'median':>8}{'p90':>8}{'min':>8}",
    ]
    for s in TRACK_STAGES:
        v = r["stages"][s]
        lines.append(f"  {_stage_label(s):<18}{v['median']:8.2f}{v['p90']:8.2f}{v['min']:8.2f}")
    if "baseline" in r:
        lines.append(f"against the baseline ({r['baseline']['config']}), run in turn with it "
                     f"(A: this config, B: the baseline; ratio: median over frames of A/B on the same frame):")
        lines.append(f"  {'stage':<18}{'A median':>10}{'B median':>10}{'A/B':>8}")
        for s in TRACK_STAGES:
            ratio = r["paired"][s]["median_ratio"]
            lines.append(f"  {_stage_label(s):<18}{r['stages'][s]['median']:10.2f}{r['baseline']['stages'][s]['median']:10.2f}"
                         f"{'-' if ratio is None else f'{ratio:.3f}':>8}")
    med = r["stages"]["total_ms"]["median"]
    lines.append(f"frames per second: {r['fps']:.1f} overall (image reading and Python included, "
                 f"{r['elapsed_s']:.1f} s), {1e3 / med:.1f} from the median step latency {med:.2f} ms")
    st = r["states"]
    lines.append(f"link states (last run): {100 * st['tracked']:.1f}% tracked, {100 * st['filled']:.1f}% filled, "
                 f"{100 * st['lost']:.1f}% lost")
    a = r["accuracy"]
    if a is None:
        lines.append("accuracy: no ground truth")
    else:
        def mm(x):
            return "-" if x is None else f"{x:.1f} mm"
        for key, label in (("in_view", "in view"), ("all", "all")):
            g = a[key]
            lines.append(f"accuracy (last run, {label}, {g['n']} link-frames): success {_pct(g['success'])}, "
                         f"median translation {mm(g['t_median_mm'])}, median ADD {mm(g['add_median_mm'])}")
        lines.append(f"  tip ({a['tip_link']}) median error over all frames {mm(a['tip_median_mm'])}")
    return "\n".join(lines)


# --------------------------------------------------------------------------
# Accuracy over generated sequences

# The generated set, in turn: every scenario of the evaluation on the 8-link universal-joint snake, two
# combined, a 6-link snake, a 12-link thin one, a wide-angle lens, and the iiwa (revolute joints) slow
# and fast. Each is a URDF arm with its cone-model arm.json beside it (synth's arm models).
ACCURACY_SET = (
    {"scenario": "basic", "links": 8}, {"scenario": "occluder", "links": 8}, {"scenario": "leaving", "links": 8},
    {"scenario": "clutter", "links": 8}, {"scenario": "fast", "links": 8}, {"scenario": "rig", "links": 8},
    {"scenario": "basic,lighting", "links": 8}, {"scenario": "clutter,rig", "links": 6},
    {"scenario": "basic", "links": 12, "tube_diameter": 0.016}, {"scenario": "wide", "links": 8},
    {"scenario": "basic", "arm_type": "iiwa"}, {"scenario": "fast", "arm_type": "iiwa"},
)
ARM_MODELS = ("urdf", "cone", "both")


def _arm_label(spec: dict) -> str:
    if spec.get("arm_type") == "iiwa":
        return "iiwa"
    return f"snake{spec['links']}" + ("thin" if spec.get("tube_diameter") else "")


def _accuracy_specs(sequences: int, seed: int) -> list[dict]:
    return [dict(ACCURACY_SET[i % len(ACCURACY_SET)], seed=seed + i) for i in range(sequences)]


def _joints_of(r: dict, frames: int) -> dict | None:
    """The tracking result's joint positions as joint name -> (frames,), NaN where a frame has none."""
    if not r.get("joint_names"):
        return None
    out = {n: np.full(frames, np.nan) for n in r["joint_names"]}
    for row, f in zip(r["joints"], r["frames"]):
        for n, v in zip(r["joint_names"], row):
            out[n][f] = v
    return out


def _track_evaluated(path: str, cfg: str) -> tuple[dict, dict]:
    """Tracks one sequence (a folder or a sequence file) with a configuration (JSON text): the
    tracking result and its evaluation (with the joint errors where the sequence has true joints)."""
    from ..evaluation import evaluate_poses
    from ..tracking import track_sequence
    r = track_sequence(path, config=cfg, quiet=True)
    seq = r["sequence"]
    return r, evaluate_poses(seq, r["poses"], r["states"], joints=_joints_of(r, seq.frames))


def _track_and_evaluate(path: str, cfg: str) -> tuple[dict, dict, dict]:
    """The tracking result, its overall figures and its per-frame ones (per link) of one sequence."""
    r, ev = _track_evaluated(path, cfg)
    return r, ev["overall"], ev["per_frame"]


def _cone_joint_median(path: str, r: dict) -> float | None:
    """The median joint error of a cone-model tracking result: its link poses turned into the URDF
    arm's joints (inverse kinematics within the limits), against the true joints."""
    from .. import synth
    from ..evaluation import joint_errors, joints_from_link_poses
    seq = _core.Sequence.open(synth.arm_model_sequence(path, "urdf"))
    F = seq.frames
    poses = {n: np.full((F, 4, 4), np.nan) for n in seq.arm.link_names}
    for n in poses:
        poses[n][r["frames"]] = r["poses"][n]
    j = joint_errors(seq, joints_from_link_poses(seq.arm, poses), np.arange(F))
    return j.get("median_deg") if j else None


def _configs(config: str | None, baseline: str | None) -> tuple[str, str | None]:
    """A configuration and an optional baseline ('defaults' or a file) as JSON text, checked."""
    cfg = json.dumps(_config_dict(config))
    return cfg, None if baseline is None else json.dumps(_config_dict(None if baseline == "defaults" else baseline))


def _add_row(row: dict, path: str, base_cfg: str | None, rows: list, progress) -> None:
    """Appends a finished row, with the baseline's success on the same sequence when there is one."""
    if base_cfg is not None:
        row["baseline_success"] = _track_and_evaluate(path, base_cfg)[1]["success"]
    rows.append(row)
    if progress:
        progress(row)


def _accuracy_task(spec: dict, path: str, frames: int, width: int, height: int, cfg: str,
                   base_cfg: str | None, arm_model: str = "urdf") -> dict:
    """One sequence of the set: generated when missing, tracked with the arm model(s) asked for,
    evaluated (a task of batch.run_tasks)."""
    from .. import synth
    if not os.path.isfile(os.path.join(path, "urdf.sequence.json")):
        synth.generate(path, frames=frames, width=width, height=height, progress=False, **spec)
    main = synth.arm_model_sequence(path, "cone" if arm_model == "cone" else "urdf")
    r, ev = _track_evaluated(main, cfg)
    o, j = ev["overall"], ev["joints"]
    row = dict(scenario=spec["scenario"], links=len(r["poses"]), arm=_arm_label(spec), seed=spec["seed"], dir=path,
               success=o["success"], t_median_mm=o["t_median_mm"],
               out_of_view_add_mm=o["out_of_view"]["add_median_mm"],
               joint_median_deg=j.get("median_deg") if j else None,
               step_ms=float(np.median([t["total_ms"] for t in r["timings"]])))
    if arm_model == "both":
        rc, evc = _track_evaluated(synth.arm_model_sequence(path, "cone"), cfg)
        row["cone_success"] = evc["overall"]["success"]
        row["cone_joint_median_deg"] = _cone_joint_median(path, rc)
    if base_cfg is not None:
        row["baseline_success"] = _track_and_evaluate(main, base_cfg)[1]["success"]
    return row


def bench_accuracy(sequences: int = len(ACCURACY_SET), frames: int = 60, seed: int = 1000, config: str | None = None,
                   cache: str | None = None, width: int = 640, height: int = 480, progress=None,
                   baseline: str | None = None, ray: str | None = None, arm_model: str = "urdf") -> dict:
    """Tracks `sequences` generated sequences (ACCURACY_SET in turn, seeds seed, seed+1, ...).

    arm_model: track each sequence's URDF arm ("urdf", joint space), its
    cone-model arm.json ("cone"), or both ("both": the cone model's figures
    go to cone_success and cone_joint_median_deg beside the URDF's, the
    latter from its link poses by inverse kinematics) -- the same images
    either way.

    cache: a folder that keeps the generated sequences, so that another
    configuration runs on the same set (each is generated when missing);
    without it they go to a temporary folder. baseline: a second
    configuration ("defaults" for the defaults) tracked on every sequence
    too, for a paired comparison (one sequence swings by tens of points
    between nearby configurations, so only the differences pair by pair
    tell two apart). progress: called with each sequence's row as it
    finishes. Returns a dict: rows (scenario, links, arm, seed, dir, success,
    t_median_mm, out_of_view_add_mm, joint_median_deg (None without joint
    estimates), step_ms, and with a baseline baseline_success),
    mean_success, stderr_success, mean_joint_median_deg, config, arm_model; with a
    baseline also baseline, paired (mean and standard error of success -
    baseline_success, sequences better, worse). ray: run the sequences as
    Ray tasks (see batch: "local" or a cluster's address). A sequence that
    fails gives a row with its error and no figures; the others go on.
    """
    from ..batch import run_tasks
    if sequences < 1 or frames < 2:
        raise ValueError(f"bench accuracy: need at least 1 sequence of at least 2 frames, got {sequences} x {frames}")
    if arm_model not in ARM_MODELS:
        raise ValueError(f"bench accuracy: unknown arm model '{arm_model}' (expected one of {', '.join(ARM_MODELS)})")
    cfg, base_cfg = _configs(config, baseline)
    root = cache or tempfile.mkdtemp(prefix="linktrack-bench-accuracy-")
    specs = _accuracy_specs(sequences, seed)
    tasks = []
    for spec in specs:
        name = f"{spec['scenario'].replace(',', '+')}-{_arm_label(spec)}-seed{spec['seed']}-{frames}f-{width}x{height}"
        tasks.append((spec, os.path.join(root, name), frames, width, height, cfg, base_cfg, arm_model))

    def finished(i, row):
        if "error" in row and "success" not in row:
            row = dict(scenario=specs[i]["scenario"], links=specs[i].get("links"), arm=_arm_label(specs[i]),
                       seed=specs[i]["seed"], dir=tasks[i][1], success=None, t_median_mm=None,
                       out_of_view_add_mm=None, joint_median_deg=None, step_ms=None, error=row["error"],
                       **({"cone_success": None, "cone_joint_median_deg": None} if arm_model == "both" else {}))
        rows_by_index[i] = row
        if progress:
            progress(row)

    rows_by_index = {}
    try:
        run_tasks(_accuracy_task, tasks, ray=ray, on_result=finished)
    finally:
        if cache is None:
            shutil.rmtree(root, ignore_errors=True)
    rows = [rows_by_index[i] for i in range(len(tasks))]
    mean, stderr = _mean_stderr([r["success"] for r in rows
                                 if r["success"] is not None and np.isfinite(r["success"])])
    out = {"rows": rows, "config": config or "defaults", "frames": frames, "machine": machine(),
           "arm_model": arm_model, "mean_success": mean, "stderr_success": stderr}
    joint = [r["joint_median_deg"] for r in rows if r["joint_median_deg"] is not None]
    out["mean_joint_median_deg"] = float(np.mean(joint)) if joint else None
    if arm_model == "both":
        out["mean_cone_success"] = _mean_stderr([r["cone_success"] for r in rows if r["cone_success"] is not None])[0]
        cj = [r["cone_joint_median_deg"] for r in rows if r["cone_joint_median_deg"] is not None]
        out["mean_cone_joint_median_deg"] = float(np.mean(cj)) if cj else None

    if base_cfg is not None:
        d = np.array([r["success"] - r["baseline_success"] for r in rows
                      if r["success"] is not None and r.get("baseline_success") is not None], float)
        mean, stderr = _mean_stderr(d)
        out["baseline"] = baseline
        out["paired"] = {"n": int(d.size), "mean": mean, "stderr": stderr,
                         "better": int((d > 0).sum()), "worse": int((d < 0).sum())}
    return out


# --------------------------------------------------------------------------
# Command line
