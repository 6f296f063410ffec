"""The ``linktrack`` command line: one sub-command per job.

Every sub-command turns a linktrack error into a one-line message on stderr
and exit status 2 (no traceback): bad input names the file and the problem.
"""
from __future__ import annotations

import argparse
import sys

from . import _core


def _cmd_devices(args: argparse.Namespace) -> int:
    devices = _core.vulkan_devices()
    for d in devices:
        print(f"{d['name']:<40} {d['type']:<10} Vulkan {d['api_version']:<9} subgroup {d['subgroup_size']:<3} {d['driver']}")
    if args.check:
        name = _core.vulkan_selftest(args.device or "")
        print(f"compute self-test passed on {name}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="linktrack",
        description="Pose of every link of a multi-link arm from one moving camera and CAD models.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    d = sub.add_parser("devices", help="list the Vulkan devices (and run a compute self-test with --check)")
    d.add_argument("--check", action="store_true", help="run a compute shader and check its result")
    d.add_argument("--device", help="device name (or part of it) for --check")
    d.set_defaults(func=_cmd_devices)
    from . import commands  # sub-commands defined beside their modules
    commands.register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 1
    try:
        return int(args.func(args) or 0)
    except FileNotFoundError as e:
        print(f"linktrack {args.command}: {e}", file=sys.stderr)
        return 2
    except (_core.Error, _core.DeviceError, ValueError) as e:
        print(f"linktrack {args.command}: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"linktrack {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
