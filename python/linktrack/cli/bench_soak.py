"""`linktrack bench soak`: its argparse set-up and handler, over the library module linktrack.bench.soak."""
from __future__ import annotations

import argparse
import json
import sys

from .. import _core
from ..argtypes import int_at_least
from ..bench import find_shared_sample
from ..bench.soak import format_soak, soak


def register(bs) -> None:
    """Adds `bench soak` to the bench sub-parsers."""
    s = bs.add_parser("soak", help="a long run over the sample looped: memory and latency at its start and end",
                      description="Feeds the sequence's frames and camera poses in a loop to one tracker (reset "
                                  "only at the start) and reports the per-frame latency over the first and last "
                                  "--window frames and the resident memory after warm-up and at the end.")
    s.add_argument("--sequence", help="sequence folder (default: the shared sample)")
    s.add_argument("--frames", type=int_at_least(2), default=20000, help="frames tracked in all (default 20000)")
    s.add_argument("--window", type=int_at_least(1), default=500,
                   help="frames at the start and at the end whose median latency is compared (default 500)")
    s.add_argument("--sample-every", type=int_at_least(1), default=100,
                   help="sample the memory every N frames (default 100)")
    s.add_argument("--config", metavar="FILE", help="tracker configuration (JSON; default: the defaults)")
    s.add_argument("--device", help="Vulkan device name, or 'cpu' for the C++ reference")
    s.add_argument("--json", metavar="FILE", help="also write the figures and the memory samples as JSON")
    s.add_argument("--quiet", action="store_true", help="no progress line")

    def run(args: argparse.Namespace) -> int:
        path = args.sequence or find_shared_sample()
        if not path:
            raise _core.Error("bench soak: no --sequence given and no shared sample found")
        cfg = json.loads(_core.check_tracker_config(args.config) if args.config else _core.default_tracker_config())
        if args.device is not None:
            cfg["device"] = args.device

        def progress(done):
            if not args.quiet:
                print(f"\r  {done} / {args.frames} frames", end="", file=sys.stderr, flush=True)
        r = soak(path, args.frames, args.window, args.sample_every, json.dumps(cfg), progress)
        if not args.quiet:
            print(file=sys.stderr)
        print(format_soak(r))
        if args.json:
            with open(args.json, "w") as f:
                json.dump(r, f, indent=1)
        return 0
    s.set_defaults(func=run)
