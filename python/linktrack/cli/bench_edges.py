"""`linktrack bench edges`: its argparse set-up and handler, over the library module linktrack.bench.edges."""
from __future__ import annotations

import argparse
import time

from ..argtypes import int_at_least
from ..bench.edges import bench_edges, format_edges


def run_edges(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    r = bench_edges(args.sequence, args.frame, args.runs, args.warmup)
    print(format_edges(r))
    print(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


def register(bs) -> None:
    """Adds `edges` to the bench sub-commands `bs`."""
    e = bs.add_parser("edges", help="the edge stage part by part, beside OpenCV's Canny + distance transform",
                      description="Times the edge stage (colour Canny, grouping, directions, distance transform) "
                                  "on one frame, over the tracker's region and the whole image, in turn with "
                                  "OpenCV's grey Canny + exact distance transform of the same frame.")
    e.add_argument("--sequence", help="sequence folder (default: the shared sample, else a generated one)")
    e.add_argument("--frame", type=int_at_least(0), default=0, help="frame index (default 0)")
    e.add_argument("--runs", type=int_at_least(1), default=30, help="timed rounds (default 30)")
    e.add_argument("--warmup", type=int_at_least(0), default=3, help="untimed rounds first (default 3)")
    e.set_defaults(func=run_edges)
