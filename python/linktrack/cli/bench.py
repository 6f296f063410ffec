"""`linktrack bench`: its argparse set-up and handler, over the library module linktrack.bench."""
from __future__ import annotations

import argparse
import numpy as np
import time

from ..argtypes import int_at_least
from ..bench import ACCURACY_SET, ARM_MODELS, _pct, bench_accuracy, bench_engine, bench_track, format_engine, format_track, sequence_source


def run_engine(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    r = bench_engine(args.sequence, args.frame, args.A, args.B, args.delta_deg, args.runs, args.warmup,
                     args.threads, args.devices, args.device or "")
    print(format_engine(r, args.runs, args.warmup))
    print(f"done in {time.perf_counter() - t0:.1f} s")
    if r["agreement"] is not None and not r["agreement"]["ok"]:
        return 1
    if r.get("threads_identical") is False:
        return 1
    return 0


def run_track(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    r = bench_track(args.sequence, args.config, args.runs, args.frames, args.device, baseline=args.baseline)
    print(format_track(r))
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


def _accuracy_row(r: dict) -> str:
    def num(x, spec):
        return "-" if x is None or not np.isfinite(x) else format(x, spec)

    line = (f"{r['scenario']:<18}{r['arm']:<12}{r['seed']:>6}{_pct(r['success']):>10}{num(r['t_median_mm'], '.1f'):>10}"
            f"{num(r['out_of_view_add_mm'], '.1f'):>12}{num(r['joint_median_deg'], '.2f'):>10}{num(r['step_ms'], '.1f'):>9}")
    if "cone_success" in r:
        line += f"{_pct(r['cone_success']):>9}{num(r['cone_joint_median_deg'], '.2f'):>10}"
    if "baseline_success" in r:
        line += f"{_pct(r['baseline_success']):>11}"
    if r.get("error"):
        line += f"  failed: {r['error']}"
    return line


def _accuracy_header(baseline: bool, cone: bool = False) -> str:
    head = (f"{'scenario':<18}{'arm':<12}{'seed':>6}{'success':>10}{'t mm':>10}{'out ADD mm':>12}{'joint deg':>10}"
            f"{'ms':>9}" + (f"{'cone':>9}{'cone deg':>10}" if cone else "") + (f"{'baseline':>11}" if baseline else ""))
    return head + "\n" + "-" * len(head)


def run_accuracy(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    print(f"{args.sequences} generated sequences of {args.frames} frames (seeds {args.seed}-"
          f"{args.seed + args.sequences - 1}), config: {args.config or 'defaults'}")
    print("success: in-view link-frames (at least half inside the image) with ADD < 10% of the link's diameter; "
          "t: median translation error in view; out ADD: median ADD of links out of view; joint: median joint "
          f"error over all joints and frames; arm model: {args.arm_model}"
          + (" (columns 'cone': the cone model's success on the same images, and its median joint error, "
             "its link poses turned into joints by inverse kinematics)" if args.arm_model == "both" else ""))
    if args.baseline:
        print(f"baseline: {args.baseline}, tracked on every sequence too (column 'baseline')")
    header = _accuracy_header(bool(args.baseline), args.arm_model == "both")
    print(header, flush=True)
    r = bench_accuracy(args.sequences, args.frames, args.seed, args.config, args.cache, args.width, args.height,
                       progress=lambda row: print(_accuracy_row(row), flush=True), baseline=args.baseline,
                       ray=args.ray, arm_model=args.arm_model)
    print("-" * len(header.splitlines()[0]))
    if r["mean_success"] is not None:
        se = "" if r["stderr_success"] is None else f" +- {100 * r['stderr_success']:.1f} (standard error)"
        print(f"mean in-view success {100 * r['mean_success']:.1f}%{se} over {len(r['rows'])} sequences")
    if r.get("mean_cone_success") is not None:
        print(f"mean in-view success with the cone model on the same images {100 * r['mean_cone_success']:.1f}%"
              + ("" if r.get("mean_cone_joint_median_deg") is None else
                 f", mean median joint error {r['mean_cone_joint_median_deg']:.2f} deg"))
    if r["mean_joint_median_deg"] is not None:
        print(f"mean of the sequences' median joint errors {r['mean_joint_median_deg']:.2f} deg")
    p = r.get("paired")
    if p and p["mean"] is not None:
        se = "" if p["stderr"] is None else f" +- {100 * p['stderr']:.1f} (standard error)"
        print(f"paired against the baseline: {100 * p['mean']:+.1f} points{se}; better on {p['better']}, "
              f"worse on {p['worse']} of {p['n']} sequences")
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


def run_spread(args: argparse.Namespace) -> int:
    from ..bench.spread import bench_spread, failing_link_frames
    t0 = time.perf_counter()
    with sequence_source(args.sequence, 30) as (path, source):
        print(f"{path} ({source}): {args.runs} runs, meshes scaled by f and their scale by 1/f "
              f"(f = 1: as given), config: {args.config or 'defaults'}")
        head = f"{'f':>6}{'success':>10}{'t mm':>8}" + (f"{'baseline':>11}" if args.baseline else "")
        print(head + "\n" + "-" * len(head), flush=True)

        def row(r):
            line = f"{r['factor']:>6.1f}{_pct(r['success']):>10}{r['t_median_mm']:>8.1f}"
            print(line + (f"{_pct(r['baseline_success']):>11}" if "baseline_success" in r else ""), flush=True)

        r = bench_spread(path, args.runs, args.config, args.baseline, progress=row)
    print("-" * len(head))
    sd = "" if r["std"] is None else f", sd {100 * r['std']:.1f}"
    print(f"in-view success: mean {100 * r['mean']:.1f}%{sd}, range {_pct(r['min'])} - {_pct(r['max'])}")
    # Where the runs fail alike: what a change must fix, rather than what a run drew.
    common = failing_link_frames(r["failures"], args.runs, (args.runs + 1) // 2)
    print("in-view link-frames failing in at least half of the runs:" + ("".join(f"\n  {c}" for c in common)
                                                                          if common else " none"))
    p = r.get("paired")
    if p:
        sd = "" if p["std"] is None else f" (sd {100 * p['std']:.1f})"
        print(f"paired against the baseline: {100 * p['mean']:+.1f} points{sd}; better on {p['better']}, "
              f"worse on {p['worse']} of {len(r['rows'])} runs")
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


def register(sub, more=()) -> None:
    """Adds `bench` to the sub-commands `sub`; each of `more` (a function of the bench
    sub-parsers) adds a bench of its own module."""
    from .track_many import add_ray_argument
    p = sub.add_parser("bench", help="benchmarks: the template engine, the tracker, its accuracy",
                       description="Benchmarks behind the speed claims. Results are checked before they are timed.")
    p.set_defaults(func=lambda args: (p.print_help(), 1)[1])
    bs = p.add_subparsers(dest="bench", metavar="BENCH")

    e = bs.add_parser("engine", help="template scoring: Vulkan device vs C++ reference on 1 and all threads",
                      description="Scores one frame's templates (every link at (2A+1)(2B+1) hypotheses around its "
                                  "true pose) against the frame's edge distance image; checks the device against "
                                  "the C++ reference, then times both.")
    e.add_argument("--sequence", help="sequence folder (default: the shared sample, else a generated one)")
    e.add_argument("--frame", type=int_at_least(0), default=0, help="frame index (default 0)")
    e.add_argument("--A", type=int_at_least(0), default=7, help="latitude steps each side (default 7)")
    e.add_argument("--B", type=int_at_least(0), default=7, help="longitude steps each side (default 7)")
    e.add_argument("--delta-deg", type=float, default=1.0, help="grid step, degrees (default 1)")
    e.add_argument("--runs", type=int_at_least(1), default=20, help="timed runs per path (default 20)")
    e.add_argument("--warmup", type=int_at_least(0), default=3, help="untimed runs first (default 3)")
    e.add_argument("--threads", type=int_at_least(0), default=0,
                   help="threads of the multi-threaded reference run (default 0: all cores)")
    e.add_argument("--devices", choices=("all", "cpu", "vulkan"), default="all",
                   help="which paths to time (default all)")
    e.add_argument("--device", help="Vulkan device name (or part of it; default: the default device)")
    e.set_defaults(func=run_engine)

    t = bs.add_parser("track", help="the tracker over a sequence: latency by stage, frames/s, accuracy",
                      description="Runs the tracker over the sequence --runs times; reports per-stage medians "
                                  "over all frames of all runs, frames per second and the last run's accuracy.")
    t.add_argument("--sequence", help="sequence folder (default: the shared sample, else a generated one)")
    t.add_argument("--config", metavar="FILE", help="tracker configuration (JSON; default: the defaults)")
    t.add_argument("--runs", type=int_at_least(1), default=3, help="passes over the sequence (default 3)")
    t.add_argument("--frames", type=int_at_least(1), help="the first N frames only (default: all)")
    t.add_argument("--device", help="Vulkan device name, or 'cpu' for the C++ reference (default: the config's)")
    t.add_argument("--baseline", metavar="FILE",
                   help="a second configuration (JSON, or 'defaults') run in turn with the first under the same "
                        "load: prints both medians and the per-frame ratio for each stage")
    t.set_defaults(func=run_track)

    a = bs.add_parser("accuracy", help="the tracker's accuracy over a set of generated sequences",
                      description="Generates sequences over the evaluation's scenarios (another arm model among "
                                  "them) at fixed seeds, tracks each and prints its in-view success, then the "
                                  "mean with its standard error. --cache keeps the sequences for the next run.")
    a.add_argument("--sequences", type=int_at_least(1), default=len(ACCURACY_SET),
                   help=f"how many (default {len(ACCURACY_SET)}: each kind once)")
    a.add_argument("--frames", type=int_at_least(2), default=60, help="frames per sequence (default 60)")
    a.add_argument("--width", type=int_at_least(16), default=640, help="image width (default 640)")
    a.add_argument("--height", type=int_at_least(16), default=480, help="image height (default 480)")
    a.add_argument("--arm-model", choices=ARM_MODELS, default="urdf",
                   help="track the URDF arms in joint space (urdf), their cone-model arm.json (cone), or both on "
                        "the same images (default urdf)")

    a.add_argument("--seed", type=int_at_least(0), default=1000, help="first seed (default 1000)")
    a.add_argument("--config", metavar="FILE", help="tracker configuration (JSON; default: the defaults)")
    a.add_argument("--cache", metavar="DIR", help="keep the generated sequences here and reuse them")
    add_ray_argument(a)
    a.add_argument("--baseline", metavar="FILE",
                   help="a second configuration (JSON, or 'defaults') tracked on the same sequences: prints the "
                        "paired difference in success with its standard error")
    a.set_defaults(func=run_accuracy)

    s = bs.add_parser("spread", help="one sequence's accuracy under rounding-level changes of its meshes",
                      description="Tracks the sequence as given and copies whose mesh vertices are multiplied by "
                                  "f = 1.1, 1.2, ... and their scale divided by f (the geometry moves by about "
                                  "1e-7): the tracker's discrete decisions can flip on that, so one run is one "
                                  "draw. Prints each run's in-view success and their mean, sd and range.")
    s.add_argument("--sequence", help="sequence folder with ground truth (default: the shared sample)")
    s.add_argument("--runs", type=int_at_least(1), default=8, help="copies tracked, the original first (default 8)")
    s.add_argument("--config", metavar="FILE", help="tracker configuration (JSON; default: the defaults)")
    s.add_argument("--baseline", metavar="FILE",
                   help="a second configuration (JSON, or 'defaults') tracked on the same copies: prints the "
                        "paired difference")
    s.set_defaults(func=run_spread)
    for add in more:
        add(bs)
