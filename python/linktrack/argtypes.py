"""Argument types shared by the sub-commands (argparse ``type=`` callables).

They live apart from :mod:`linktrack.cli` so that library modules which
register sub-commands need not import the command line itself.
"""
from __future__ import annotations

import argparse


def int_at_least(lo: int):
    """An argparse type: an integer of at least `lo`."""
    def parse(s: str) -> int:
        try:
            v = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {s!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be at least {lo}, got {v}")
        return v
    return parse


def positive_float(s: str) -> float:
    """An argparse type: a finite number above zero."""
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {s!r}") from None
    if not (0 < v < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {s}")
    return v
