"""Many sequences (and configurations) at once: in this process, or as Ray tasks (the ``ray`` extra).

``ray``: None runs the tasks one after another in this process; "local" (or
"") starts a Ray of 2 CPUs on this machine; any other value is the address
of a running Ray cluster ("HOST:PORT", "ray://HOST:PORT" or "auto"), whose
workers must have linktrack installed. Each task builds its own Tracker and
so its own Vulkan device (lavapipe by default). A task that fails is
reported with its error while the others finish. The tracker is
deterministic, so the figures are the same either way (timings aside).

Python API::

    table = track_many(["seqA", "seqB"], out_dir="OUT", configs=[None, "fast.json"], ray="local")
    # a pandas DataFrame when pandas is installed, else a list of dicts: one row per
    # (sequence, configuration): sequence, config, out, frames, bad_frames, success,
    # t_median_mm, out_of_view_add_mm, step_ms, elapsed_s, error
"""
from __future__ import annotations

import os
import socket
import sys

import numpy as np

from .optional import require

LOCAL_CPUS = 2


def _check_address(address: str) -> None:
    """ValueError in one line when a HOST:PORT address does not accept a connection."""
    if address == "auto":
        return
    hostport = address.split("://", 1)[-1].rstrip("/")
    host, _, port = hostport.rpartition(":")
    if not host or not port.isdigit():
        raise ValueError(f"Ray address '{address}': expected HOST:PORT, ray://HOST:PORT or auto")
    try:
        socket.create_connection((host, int(port)), timeout=3.0).close()
    except OSError as e:
        raise ValueError(f"Ray address '{address}' does not answer ({e})") from e


class _Ray:
    """ray.init for the run, and ray.shutdown after it when this run started it."""

    def __init__(self, address: str):
        self.ray = require("ray", "ray", "running on Ray (--ray)")
        self.address = address
        self.started = False

    def __enter__(self):
        ray = self.ray
        if not ray.is_initialized():
            if self.address in ("", "local"):
                ray.init(num_cpus=LOCAL_CPUS, include_dashboard=False, log_to_driver=False,
                         configure_logging=False)
            else:
                _check_address(self.address)
                try:
                    ray.init(address=self.address, log_to_driver=False, configure_logging=False)
                except Exception as e:  # noqa: BLE001 - Ray raises several types for an unreachable cluster
                    raise ValueError(f"Ray address '{self.address}': {str(e).splitlines()[0]}") from e
            self.started = True
        return ray

    def __exit__(self, *exc):
        if self.started:
            self.ray.shutdown()


def _progress(total: int, desc: str, quiet: bool):
    if quiet:
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit="task", file=sys.stderr, dynamic_ncols=True)


def _guarded(fn, args):
    """fn(*args), or {"error": "Type: message"}: a task's failure is its result, not the run's."""
    try:
        return fn(*args)
    except Exception as e:  # noqa: BLE001 - every failure of one task is reported, the rest go on
        return {"error": f"{type(e).__name__}: {e}"}


def run_tasks(fn, arg_tuples: list, ray: str | None = None, desc: str = "tasks", quiet: bool = True,
              on_result=None) -> list:
    """fn(*args) for each args tuple; returns their results in the given order. A task that raises
    gives {"error": ...}. fn must be a module-level function (Ray pickles it by name).
    on_result(index, result) is called as each finishes (in finishing order under Ray)."""
    bar = _progress(len(arg_tuples), desc, quiet)
    results = [None] * len(arg_tuples)

    def done(i, r):
        results[i] = r
        if on_result:
            on_result(i, r)
        if bar is not None:
            bar.update(1)

    try:
        if ray is None:
            for i, a in enumerate(arg_tuples):
                done(i, _guarded(fn, a))
            return results
        with _Ray(ray) as rayx:
            remote = rayx.remote(num_cpus=1)(_guarded)
            pending = {remote.remote(fn, a): i for i, a in enumerate(arg_tuples)}
            while pending:
                ready, _ = rayx.wait(list(pending), num_returns=1)
                for ref in ready:
                    i = pending.pop(ref)
                    try:
                        r = rayx.get(ref)
                    except Exception as e:  # noqa: BLE001 - a worker that died
                        r = {"error": f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"}
                    done(i, r)
        return results
    finally:
        if bar is not None:
            bar.close()


def _track_task(sequence: str, out: str, config: str | None) -> dict:
    """One sequence with one configuration: tracks it into `out`, evaluates it when it has ground truth."""
    from .evaluation import evaluate_poses
    from .tracking import track_sequence
    r = track_sequence(sequence, out_dir=out, config=config, quiet=True)
    row = {"frames": len(r["frames"]), "bad_frames": len(r["problems"]),
           "step_ms": float(np.median([t["total_ms"] for t in r["timings"]])) if r["timings"] else None,
           "elapsed_s": r["elapsed_s"], "device": r["device"],
           "success": None, "t_median_mm": None, "out_of_view_add_mm": None}
    if r["sequence"].ground_truth is not None:
        o = evaluate_poses(r["sequence"], r["poses"], r["states"])["overall"]
        row.update(success=o["success"], t_median_mm=o["t_median_mm"],
                   out_of_view_add_mm=o["out_of_view"]["add_median_mm"])
    return row


def _unique_names(paths: list, fallback: str) -> list[str]:
    names, seen = [], {}
    for i, p in enumerate(paths):
        base = os.path.splitext(os.path.basename(os.path.normpath(p)))[0] if p else f"{fallback}{i}"
        if base == "sequence":  # a sequence.json: name it after its folder
            base = os.path.basename(os.path.dirname(os.path.abspath(p)))
        n = seen.get(base, 0)
        seen[base] = n + 1
        names.append(base if n == 0 else f"{base}-{n}")
    return names


def as_table(rows: list[dict]):
    """A pandas DataFrame of the rows when pandas is installed, else the rows themselves."""
    try:
        import pandas as pd
    except ImportError:
        return rows
    return pd.DataFrame(rows)


COLUMNS = ("sequence", "config", "out", "frames", "bad_frames", "success", "t_median_mm", "out_of_view_add_mm",
           "step_ms", "elapsed_s", "error")


def track_many(sequences: list, out_dir: str, configs: list | None = None, ray: str | None = None,
               quiet: bool = True, as_rows: bool = False):
    """Tracks every sequence with every configuration (None: the defaults; a JSON file, string or dict);
    output of each in OUT/<sequence>[/<config>]. Returns the table of figures (see the module doc);
    as_rows=True gives the list of dicts whatever is installed."""
    from . import _core
    if not sequences:
        raise ValueError("track-many: no sequence given")
    for s in sequences:
        if not os.path.exists(s):
            raise FileNotFoundError(f"{s}: sequence not found")
    configs = list(configs) if configs else [None]
    # Each configuration is checked here, before any task starts: a bad one is one error, not one per task.
    checked = [None if c is None else _core.check_tracker_config(c) for c in configs]
    seq_names = _unique_names(list(sequences), "sequence")
    # A configuration is named after its file; the defaults "defaults"; JSON text or a dict config<i>.
    cfg_names = _unique_names([c if isinstance(c, str) and os.path.isfile(c) else ("defaults" if c is None else None)
                               for c in configs], "config")
    tasks, meta = [], []
    for s, sn in zip(sequences, seq_names):
        for c, cn, cfg in zip(configs, cfg_names, checked):
            out = os.path.join(out_dir, sn) if len(configs) == 1 else os.path.join(out_dir, sn, cn)
            tasks.append((os.fspath(s), out, cfg))
            meta.append({"sequence": os.fspath(s), "config": cn, "out": out})
    results = run_tasks(_track_task, tasks, ray=ray, desc="sequences", quiet=quiet)
    rows = []
    for m, r in zip(meta, results):
        row = {k: None for k in COLUMNS}
        row.update(m)
        row.update(r)
        rows.append({k: row[k] for k in COLUMNS})
    return rows if as_rows else as_table(rows)


def format_rows(rows: list[dict]) -> str:
    def num(x, spec):
        return "-" if x is None or (isinstance(x, float) and not np.isfinite(x)) else format(x, spec)

    head = f"{'sequence':<28}{'config':<16}{'frames':>7}{'success':>9}{'t mm':>8}{'ms':>8}  error"
    lines = [head, "-" * len(head)]
    for r in rows:
        succ = "-" if r["success"] is None else f"{100 * r['success']:.1f}%"
        lines.append(f"{os.path.basename(os.path.normpath(r['sequence']))[:27]:<28}{str(r['config'])[:15]:<16}"
                     f"{num(r['frames'], 'd'):>7}{succ:>9}{num(r['t_median_mm'], '.1f'):>8}"
                     f"{num(r['step_ms'], '.1f'):>8}  {r['error'] or ''}")
    return "\n".join(lines)
