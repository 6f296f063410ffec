"""`linktrack track-many`: its argparse set-up and handler, over the library module linktrack.batch."""
from __future__ import annotations

import os
import time
from ..batch import COLUMNS, format_rows, track_many


def run_cli(args) -> int:
    t0 = time.perf_counter()
    rows = track_many(args.sequences, args.out, args.config, ray=args.ray, quiet=args.quiet, as_rows=True)
    print(format_rows(rows))
    os.makedirs(args.out, exist_ok=True)
    summary = os.path.join(args.out, "summary.csv")
    with open(summary, "w") as f:
        f.write(",".join(COLUMNS) + "\n")
        for r in rows:
            f.write(",".join("" if r[k] is None else str(r[k]).replace(",", ";") for k in COLUMNS) + "\n")
    failed = sum(1 for r in rows if r["error"])
    where = "in this process" if args.ray is None else f"on Ray ({args.ray or 'local'})"
    print(f"{len(rows) - failed} of {len(rows)} tasks done {where} in {time.perf_counter() - t0:.1f} s; "
          f"figures in {summary}")
    return 1 if failed else 0


def add_ray_argument(p) -> None:
    p.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                   help="run the tasks on Ray: a local Ray of 2 CPUs without ADDRESS, else the cluster at "
                        "ADDRESS (HOST:PORT, ray://HOST:PORT or auto); the 'ray' extra")


def register(sub) -> None:
    p = sub.add_parser("track-many", help="track many sequences (and configurations), optionally as Ray tasks",
                       description="Tracks every SEQ with every --config; the output of each goes to "
                                   "OUT/<sequence>[/<config>], the figures to OUT/summary.csv.")
    p.add_argument("sequences", nargs="+", metavar="SEQ", help="sequence folders")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--config", action="append", metavar="FILE",
                   help="tracker configuration (JSON); repeat it to run several (default: the defaults)")
    add_ray_argument(p)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run_cli)
