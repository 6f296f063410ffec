"""Registers the sub-commands that live in their own modules."""
from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    from . import batch, bench, bench_edges, bench_soak, demo, evaluation, synth, tracking, templates_export
    demo.register(sub)
    tracking.register(sub)
    batch.register(sub)
    synth.register(sub)
    evaluation.register(sub)
    templates_export.register(sub)
    bench.register(sub, more=(bench_edges.register, bench_soak.register))
