"""The ``linktrack`` command line: one sub-command per job.

Every sub-command turns a linktrack error into a one-line message on stderr
and exit status 2 (no traceback): bad input names the file and the problem.
A bad command-line value is one line too (exit 2), an interrupted run exits
130 and an unexpected error 3, in one line unless LINKTRACK_TRACEBACK=1.
"""
from __future__ import annotations

import argparse
import os
import sys

from .. import _core
from . import bench, bench_edges, bench_soak, demo, evaluate, export_templates, synth, track, track_many


class _Parser(argparse.ArgumentParser):
    """argparse with its errors in one line: the command, the problem, where to look."""

    def error(self, message):
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def _cmd_devices(args: argparse.Namespace) -> int:
    devices = _core.vulkan_devices()
    for d in devices:
        print(f"{d['name']:<40} {d['type']:<10} Vulkan {d['api_version']:<9} subgroup {d['subgroup_size']:<3} {d['driver']}")
    if args.check:
        name = _core.vulkan_selftest(args.device or "")
        print(f"compute self-test passed on {name}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="linktrack",
        description="Pose of every link of a multi-link arm from one moving camera and CAD models.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    d = sub.add_parser("devices", help="list the Vulkan devices (and run a compute self-test with --check)")
    d.add_argument("--check", action="store_true", help="run a compute shader and check its result")
    d.add_argument("--device", help="device name (or part of it) for --check")
    d.set_defaults(func=_cmd_devices)
    demo.register(sub)
    track.register(sub)
    track_many.register(sub)
    synth.register(sub)
    evaluate.register(sub)
    export_templates.register(sub)
    bench.register(sub, more=(bench_edges.register, bench_soak.register))
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 1
    try:
        return int(args.func(args) or 0)
    except (_core.Error, _core.DeviceError, ValueError, OSError) as e:
        print(f"linktrack {args.command}: {_one_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        print(f"linktrack {args.command}: {_one_line(e) or 'interrupted'}", file=sys.stderr)
        return 130
    except Exception as e:  # a bug, not bad input: still one line, the traceback on request
        if os.environ.get("LINKTRACK_TRACEBACK"):
            raise
        print(f"linktrack {args.command}: internal error: {type(e).__name__}: {_one_line(e)} "
              "(LINKTRACK_TRACEBACK=1 shows where)", file=sys.stderr)
        return 3


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split())


if __name__ == "__main__":
    sys.exit(main())
