"""Argument types shared by the sub-commands (argparse ``type=`` callables).

They live apart from :mod:`linktrack.cli` so that library modules which
register sub-commands need not import the command line itself.
"""
from __future__ import annotations

import argparse


def int_at_least(lo: int):
    """An argparse type: an integer of at least `lo`."""
    def parse(s: str) -> int:
        v = int(s)
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be at least {lo}, got {v}")
        return v
    return parse
