"""Plots and a short Markdown report of an evaluation (:mod:`linktrack.evaluation`).

:func:`write_report` writes into a folder: ``add.png``, ``rotation.png`` and
``axis.png`` (that error over time, one panel per link, the link's states
from status.csv shaded: tracked green, filled orange, lost red; frames where
the link is out of view hatched grey), ``tip.png`` (the tip link's distal
point error), ``joints.png`` (each joint's signed error over time, when the
evaluation has joint errors), and ``report.md`` with the tables and the
figures.
"""
from __future__ import annotations

import os

import numpy as np

STATE_COLOURS = {"tracked": "#2ca02c", "filled": "#ff7f0e", "lost": "#d62728"}


def _runs(mask: np.ndarray):
    """(start, end) index pairs of the True runs of a 1-D bool array (end exclusive)."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def _shade(ax, frames: np.ndarray, pf: dict) -> None:
    """Background bands: states (coloured) and out-of-view frames (hatched)."""
    half = 0.5
    for state, colour in STATE_COLOURS.items():
        for a, b in _runs(pf["state"] == state):
            ax.axvspan(frames[a] - half, frames[b - 1] + half, color=colour, alpha=0.15, lw=0)
    for a, b in _runs(~pf["in_view"]):
        ax.axvspan(frames[a] - half, frames[b - 1] + half, facecolor="none", edgecolor="0.6", hatch="//", lw=0)
    for a, b in _runs(pf["missing"]):
        ax.axvspan(frames[a] - half, frames[b - 1] + half, color="k", alpha=0.25, lw=0)


def plot_error_over_time(result: dict, key: str, path: str, ylabel: str, threshold: bool = False) -> str:
    """One panel per link of per_frame[link][key] over the frames; writes a PNG and returns its path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    frames = np.asarray(result["frame_list"])
    names = list(result["per_frame"])
    fig, axes = plt.subplots(len(names), 1, figsize=(10, 1.35 * len(names) + 1.0), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        pf = result["per_frame"][name]
        _shade(ax, frames, pf)
        ax.plot(frames, pf[key], color="#1f77b4", lw=1.2)
        if threshold:
            ax.axhline(result["links"][name]["success_threshold_mm"], color="k", ls="--", lw=0.8)
        ax.set_ylabel(name, rotation=0, ha="right", va="center")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("frame")
    handles = [Patch(color=c, alpha=0.3, label=s) for s, c in STATE_COLOURS.items()]
    handles += [Patch(facecolor="none", edgecolor="0.6", hatch="//", label="out of view"),
                Patch(color="k", alpha=0.25, label="missing")]
    fig.legend(handles=handles, loc="upper right", ncol=5, fontsize=8, frameon=False)
    fig.suptitle(ylabel + (" (dashed: success threshold)" if threshold else ""), x=0.02, ha="left", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_tip(result: dict, path: str) -> str:
    """The tip link's distal point error over time; writes a PNG and returns its path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = np.asarray(result["frame_list"])
    pf = result["per_frame"][result["tip_link"]]
    fig, ax = plt.subplots(figsize=(10, 2.6))
    _shade(ax, frames, pf)
    ax.plot(frames, pf["tip_mm"], color="#9467bd", lw=1.4)
    ax.set_xlabel("frame")
    ax.set_ylabel("tip error (mm)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.set_title(f"tip: distal point of {result['tip_link']}", fontsize=10, loc="left")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_joints(result: dict, path: str) -> str:
    """Each joint's signed error over time (deg, or mm for a prismatic joint), one panel per joint;
    writes a PNG and returns its path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = np.asarray(result["frame_list"])
    j = result["joints"]
    names = list(j["per_frame"])
    fig, axes = plt.subplots(len(names), 1, figsize=(10, 1.1 * len(names) + 1.0), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        err = j["per_frame"][name]
        ax.axhline(0, color="k", lw=0.6)
        ax.plot(frames, err, color="#17becf", lw=1.2)
        for a, b in _runs(~np.isfinite(err)):
            ax.axvspan(frames[a] - 0.5, frames[b - 1] + 0.5, color="k", alpha=0.25, lw=0)
        ax.set_ylabel(f"{name}\n({j['joints'][name]['unit']})", rotation=0, ha="right", va="center", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("frame")
    fig.suptitle("joint error, estimate - truth (dark: missing)", x=0.02, ha="left", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _md_num(x, spec=".1f"):
    return "–" if x is None else format(x, spec)


def _md_row(label: str, s: dict) -> str:
    pct = lambda v: "–" if v is None else f"{100 * v:.0f}%"  # noqa: E731
    return (f"| {label} | {s['n']} | {pct(s['success'])} | {_md_num(s['t_median_mm'])} "
            f"| {_md_num(s['rot_median_deg'])} "
            f"| {_md_num(s['axis_median_deg'])} | {_md_num(s['add_median_mm'])} | {_md_num(s['tip_median_mm'])} "
            f"| {s['missing']} | {pct(s['all']['success'])} | {_md_num(s['all']['add_median_mm'])} |")


def write_report(result: dict, out_dir: str) -> str:
    """Writes the PNG plots and report.md into out_dir; returns the report's path."""
    os.makedirs(out_dir, exist_ok=True)
    figs = [
        ("ADD over time", plot_error_over_time(result, "add_mm", os.path.join(out_dir, "add.png"), "ADD (mm)",
                                               threshold=True)),
        ("rotation error over time", plot_error_over_time(result, "rot_deg", os.path.join(out_dir, "rotation.png"),
                                                          "rotation error (deg)")),
        ("axis error over time", plot_error_over_time(result, "axis_deg", os.path.join(out_dir, "axis.png"),
                                                      "axis error (deg)")),
        ("tip error over time", plot_tip(result, os.path.join(out_dir, "tip.png"))),
    ]
    if result.get("joints"):
        figs.append(("joint errors over time", plot_joints(result, os.path.join(out_dir, "joints.png"))))
    o = result["overall"]
    lines = [
        "# Tracking accuracy",
        "",
        f"- sequence: `{result['sequence']}`",
        f"- prediction: `{result['prediction']}`",
        f"- frames evaluated: {result['frames']}; tip link: {result['tip_link']}",
        f"- success: {result['success_rule']}; in view: {result['in_view_rule']}",
        "",
        "Medians over the in-view link-frames (the last two columns: over all link-frames).",
        "",
        "| link | in view | success | t mm | rot deg | axis deg | ADD mm | tip mm | missing "
        "| all: success | all: ADD mm |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    lines += [_md_row(name, s) for name, s in result["links"].items()]
    lines.append(_md_row("**arm**", o))
    lines += ["", "| group | link-frames | success | t mm | rot deg | ADD mm | tip mm | missing |",
              "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for label, g in (("in view", o), ("out of view", o["out_of_view"]), ("all", o["all"])):
        succ = "–" if g["success"] is None else f"{100 * g['success']:.1f}%"
        lines.append(f"| {label} | {g['n']} | {succ} | {_md_num(g['t_median_mm'])} | {_md_num(g['rot_median_deg'])} "
                     f"| {_md_num(g['add_median_mm'])} | {_md_num(g['tip_median_mm'])} | {g['missing']} |")
    if result.get("by_state"):
        lines += ["", "| state | link-frames | success | ADD mm |", "|---|---:|---:|---:|"]
        for s, g in result["by_state"].items():
            lines.append(f"| {s} | {g['n']} | {100 * g['success']:.1f}% | {_md_num(g['add_median_mm'])} |")
    j = result.get("joints")
    if j:
        lines += ["", "| joint | type | median | p90 | unit | missing |", "|---|---|---:|---:|---|---:|"]
        for name, r in j["joints"].items():
            lines.append(f"| {name} | {r['type']} | {_md_num(r['median'], '.2f')} | {_md_num(r['p90'], '.2f')} "
                         f"| {r['unit']} | {r['missing']} |")
        lines += ["", f"Median joint error over all angular joints and frames: {_md_num(j.get('median_deg'), '.2f')} deg "
                      f"(p90 {_md_num(j.get('p90_deg'), '.2f')} deg)."]
    lines.append("")
    lines.append("Shading: green tracked, orange filled, red lost (status.csv); hatched: out of view; dark: missing.")
    for title, path in figs:
        lines += ["", f"## {title}", "", f"![{title}]({os.path.basename(path)})"]
    report = os.path.join(out_dir, "report.md")
    with open(report, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    return report
