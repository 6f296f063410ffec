"""``linktrack demo``: the README's first command runs this.

It makes the built-in demo sequence (a synthetic snake arm with ground truth,
generated deterministically by ``linktrack synth`` into ``demo-out/``, once),
tracks it with the default configuration, evaluates the result and prints the
accuracy table and where everything was written: the tracking output, an
overlay video and the plots with their report.
"""
from __future__ import annotations

import argparse
import os
import time

from .. import _core

DEMO_FRAMES = 120
DEMO_SEED = 3


def _default_out() -> str:
    # The repository root when run from a checkout, else the working directory.
    here = os.path.dirname(os.path.abspath(__file__))
    for base in (os.getcwd(), os.path.normpath(os.path.join(here, "..", "..", ".."))):
        if os.path.isfile(os.path.join(base, "pyproject.toml")) and os.path.isdir(os.path.join(base, "core")):
            return os.path.join(base, "demo-out")
    return os.path.join(os.getcwd(), "demo-out")


def _make_demo_sequence(path: str, quiet: bool) -> None:
    from .. import synth
    synth.generate(path, frames=DEMO_FRAMES, seed=DEMO_SEED, scenario="basic", static_background=True,
                   progress=not quiet)


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    out = os.path.abspath(args.out or _default_out())
    if args.device != "cpu":
        print(f"Vulkan compute self-test passed on {_core.vulkan_selftest(args.device or '')}")
    seq_dir = args.sequence or os.path.join(out, "sequence")
    if not args.sequence and not os.path.isfile(os.path.join(seq_dir, "sequence.json")):
        print(f"generating the demo sequence ({DEMO_FRAMES} frames, seed {DEMO_SEED}) in {seq_dir}")
        _make_demo_sequence(seq_dir, args.quiet)
    track_dir = os.path.join(out, "track")
    overlay = os.path.join(out, "overlay.avi")
    plots_dir = os.path.join(out, "plots")
    from .. import evaluation, plots, tracking
    config = None if args.device is None else {"device": args.device}
    res = tracking.track_sequence(seq_dir, track_dir, config, overlay, quiet=args.quiet, overwrite=True)
    n = len(res["frames"])
    import numpy as np
    ms = float(np.median([t["total_ms"] for t in res["timings"]]))
    print(f"tracked {n} frames of {seq_dir} on {res['device']}: {ms:.1f} ms per frame (median)")
    seq = res["sequence"]
    if seq.ground_truth is not None:
        r = evaluation.evaluate(seq, track_dir)
        print(evaluation.format_table(r))
        evaluation.write_json(r, os.path.join(out, "accuracy.json"))
        report = plots.write_report(r, plots_dir)
    else:
        report = None
    print("outputs:")
    print(f"  tracking output  {track_dir}  (TUM per link, status.csv, rig.csv, timings.csv)")
    print(f"  overlay video    {overlay}")
    if report:
        print(f"  accuracy         {os.path.join(out, 'accuracy.json')}")
        print(f"  plots, report    {report}")
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="generate the built-in demo sequence, track it, evaluate it",
                       description="Generates the built-in demo sequence (synthetic, with ground truth) unless "
                                   "--sequence is given, tracks it, prints the accuracy and writes an overlay video "
                                   "and plots.")
    p.add_argument("--sequence", help="track this sequence folder instead of the built-in demo")
    p.add_argument("--out", help="output folder (default: demo-out/ in the repository)")
    p.add_argument("--device", help="Vulkan device name, or 'cpu' for the C++ reference")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)
