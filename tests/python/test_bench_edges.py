"""linktrack bench edges: it runs on the sample, prints every part beside the reference, and
the region it times is the tracker's (the frame's edges inside it are the whole image's)."""
from __future__ import annotations

import numpy as np

import linktrack
from linktrack import cli
from linktrack.bench import edges as bench_edges


def test_bench_edges_on_the_sample(sample_dir, capsys):
    rc = cli.main(["bench", "edges", "--sequence", sample_dir, "--runs", "2", "--warmup", "1"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    for field in ("tracker region", "whole image", "colour Canny", "grouping", "directions", "distance transform",
                  "whole stage", "OpenCV grey Canny + distanceTransform", "whole stage / reference, tracker region",
                  "whole stage / reference, whole image", "machine: "):
        assert field in out, f"'{field}' missing from:\n{out}"


def test_bench_edges_figures(sample_dir):
    r = bench_edges.bench_edges(sample_dir, runs=2, warmup=0)
    W, H = r["size"]
    x, y, w, h = r["region"]
    assert 0 <= x and 0 <= y and x + w <= W and y + h <= H and w * h > 0
    for label in ("tracker region", "whole image"):
        p = r["paths"][label]
        assert p["total_ms"]["median"] > 0
        assert p["total_ms"]["median"] >= p["distance_ms"]["median"]
        assert r["ratio"][label] > 0
    assert r["edge_pixels"]["tracker region"] <= r["edge_pixels"]["whole image"]
    assert r["edge_pixels"]["reference"] > 0


def test_the_region_holds_the_arm_and_is_clipped(sample_dir):
    seq = linktrack.Sequence.open(sample_dir)
    cfg = bench_edges._config_dict()
    x, y, w, h = bench_edges.tracker_region(seq, seq.initial_poses, 0, cfg["edges"]["roi_margin_px"])
    # The links' origins project inside it; a bigger margin never gives a smaller region.
    T_cam_world = np.linalg.inv(seq.camera_poses[0])
    K = np.asarray(seq.camera.K)
    for name in seq.arm.link_names:
        p = (T_cam_world @ seq.initial_poses[name])[:3, 3]
        u, v = (K @ (p / p[2]))[:2]
        if 0 <= u < seq.camera.width and 0 <= v < seq.camera.height:
            assert x <= u <= x + w and y <= v <= y + h, name
    X, Y, Wd, Hd = bench_edges.tracker_region(seq, seq.initial_poses, 0, cfg["edges"]["roi_margin_px"] + 40)
    assert X <= x and Y <= y and X + Wd >= x + w and Y + Hd >= y + h
    assert X >= 0 and Y >= 0 and X + Wd <= seq.camera.width and Y + Hd <= seq.camera.height


def test_bad_runs_are_refused():
    import pytest
    with pytest.raises(ValueError, match="runs must be at least 1"):
        bench_edges.bench_edges(None, runs=0)
