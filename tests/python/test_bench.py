"""linktrack bench engine / track / accuracy: they run, check before timing, and print their fields.

Tiny settings (a 3x3 grid, two runs, a few frames) keep this fast; the
figures themselves are not judged here (speed claims are the benchmarks' job).
"""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from linktrack import bench, cli


def run(argv: list[str], capsys) -> tuple[int, str, str]:
    rc = cli.main(["bench", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_bench_engine_on_the_sample(sample_dir, capsys):
    rc, out, err = run(["engine", "--sequence", sample_dir, "--A", "1", "--B", "1", "--runs", "2",
                        "--warmup", "1", "--threads", "2"], capsys)
    assert rc == 0, err
    assert "640x480" in out
    assert "N = (2*1+1)(2*1+1) = 9" in out
    assert "agreement, device vs C++ reference" in out and ": OK" in out
    assert "C++ reference on several threads vs one thread: identical" in out
    for field in ("median", "min", "p90", "templ/s", "samples/s", "upload", "dispatch", "readback",
                  "cpu reference, 1 thread", "cpu reference, 2 threads", "vulkan: ",
                  "device / cpu 1-thread time ratio", "machine: ", "cores", "load average"):
        assert field in out, f"'{field}' missing from:\n{out}"
    # A 3x3 grid has one coarse point, whose neighbourhood is the whole grid: the same best always.
    assert "coarse-to-fine on vulkan" in out and "best template in 100.0% of" in out


def test_coarse_to_fine_visits_the_coarse_points_and_their_neighbours():
    assert bench.coarse_indices(2, 1) == [0 * 3 + 1, 2 * 3 + 1, 4 * 3 + 1]  # a in {-2, 0, 2}, b = 0
    assert len(bench.coarse_indices(7, 7)) == 49


def test_bench_engine_cpu_only_skips_the_check(sample_dir, capsys):
    rc, out, err = run(["engine", "--sequence", sample_dir, "--A", "0", "--B", "1", "--runs", "2",
                        "--warmup", "0", "--devices", "cpu", "--threads", "1"], capsys)
    assert rc == 0, err
    assert "agreement: not checked" in out
    assert "cpu reference, 1 thread" in out and "vulkan: " not in out and "time ratio" not in out


def test_bench_track_on_the_sample(sample_dir, capsys):
    rc, out, err = run(["track", "--sequence", sample_dir, "--runs", "2", "--frames", "3"], capsys)
    assert rc == 0, err
    assert "3 frames x 2 runs" in out and "over 6 frames of all runs" in out
    for field in ("edges", "match", "align", "fill", "refine", "engine upload", "engine dispatch",
                  "engine readback", "total", "frames per second", "device: ", "success", "median translation"):
        assert field in out, f"'{field}' missing from:\n{out}"


def test_bench_track_against_a_baseline_in_turn(sample_dir, tmp_path, capsys):
    """The configuration and the baseline both run, on the same frames: the wider grid's templates are
    counted and every stage is paired (the ratios themselves are not asserted: measured under a shared
    machine's load they say nothing about the code)."""
    wide = tmp_path / "wide.json"
    wide.write_text(json.dumps({"grid": {"A": 7, "B": 7}, "reacquire": {"enabled": False}}))
    r = bench.bench_track(sample_dir, str(wide), runs=2, frames=3, baseline="defaults")
    assert r["baseline"]["config"] == "defaults" and r["config"] == str(wide)
    assert r["hypotheses"] == 15 * 15 and r["frames"] == 3
    assert set(r["paired"]) == set(r["stages"]) == set(r["baseline"]["stages"]) == set(bench.TRACK_STAGES)
    for s in bench.TRACK_STAGES:
        ratio = r["paired"][s]["median_ratio"]
        assert ratio is None or (np.isfinite(ratio) and ratio > 0), (s, ratio)
        assert r["stages"][s]["min"] <= r["stages"][s]["median"] <= r["stages"][s]["p90"]
    rc, out, err = run(["track", "--sequence", sample_dir, "--runs", "1", "--frames", "2", "--config", str(wide),
                        "--baseline", "defaults"], capsys)
    assert rc == 0, err
    assert "against the baseline (defaults)" in out and "A/B" in out, out


def test_bench_accuracy_generates_tracks_and_reuses_its_set(tmp_path, capsys):
    cache = str(tmp_path / "set")
    rc, out, err = run(["accuracy", "--sequences", "2", "--frames", "4", "--seed", "7", "--cache", cache], capsys)
    assert rc == 0, err
    assert "basic" in out and "occluder" in out and "mean in-view success" in out and "standard error" in out
    stamps = {p: p.stat().st_mtime_ns for p in (tmp_path / "set").glob("*/sequence.json")}
    r = bench.bench_accuracy(2, 4, 7, cache=cache, width=640, height=480)
    assert len(stamps) == 2 and all(p.stat().st_mtime_ns == t for p, t in stamps.items()), "generated anew"
    assert [row["scenario"] for row in r["rows"]] == ["basic", "occluder"] and [row["seed"] for row in r["rows"]] == [7, 8]
    succ = [row["success"] for row in r["rows"]]
    assert all(0.0 <= v <= 1.0 for v in succ)
    assert r["mean_success"] == pytest.approx(np.mean(succ))
    assert r["stderr_success"] == pytest.approx(np.std(succ, ddof=1) / np.sqrt(2))
    # The same set, tracked again: the same figures.
    assert f"{100 * r['mean_success']:.1f}%" in out
    assert sorted(p.name for p in (tmp_path / "set").iterdir()) == sorted(
        os.path.basename(row["dir"]) for row in r["rows"])
    # Other arms come in the set: 6 and 12 links (thin), a wide-angle lens, the iiwa slow and fast.
    kinds = {(s["scenario"], bench._arm_label(s)) for s in bench.ACCURACY_SET}
    assert {("clutter,rig", "snake6"), ("basic", "snake12thin"), ("wide", "snake8"), ("basic", "iiwa"),
            ("fast", "iiwa")} <= kinds
    assert [row["arm"] for row in r["rows"]] == ["snake8", "snake8"]
    assert all(row["joint_median_deg"] is not None and row["joint_median_deg"] >= 0 for row in r["rows"])


def test_bench_accuracy_tracks_the_same_images_with_either_arm_model(tmp_path, capsys):
    cache = str(tmp_path / "set")
    rc, out, err = run(["accuracy", "--sequences", "1", "--frames", "3", "--seed", "7", "--cache", cache,
                        "--width", "160", "--height", "120", "--arm-model", "both"], capsys)
    assert rc == 0, err
    assert "joint deg" in out and "cone model's success on the same images" in out, out
    assert "mean of the sequences' median joint errors" in out
    urdf = bench.bench_accuracy(1, 3, 7, cache=cache, width=160, height=120)
    cone = bench.bench_accuracy(1, 3, 7, cache=cache, width=160, height=120, arm_model="cone")
    both = bench.bench_accuracy(1, 3, 7, cache=cache, width=160, height=120, arm_model="both")
    assert len(os.listdir(cache)) == 1  # one set of images for the three
    assert both["rows"][0]["success"] == urdf["rows"][0]["success"]
    assert both["rows"][0]["cone_success"] == cone["rows"][0]["success"]
    assert urdf["rows"][0]["joint_median_deg"] is not None and both["mean_cone_success"] == cone["mean_success"]
    assert cone["rows"][0]["joint_median_deg"] is None  # the cone model writes no joints
    assert both["rows"][0]["cone_joint_median_deg"] >= 0  # its poses turned into joints
    assert "cone deg" in out and "mean median joint error" in out
    with pytest.raises(ValueError, match="unknown arm model"):
        bench.bench_accuracy(1, 3, 7, cache=cache, arm_model="ball")


def test_bench_engine_without_the_sample_generates_an_arm(monkeypatch, capsys):
    from linktrack import bench
    monkeypatch.setattr(bench, "find_shared_sample", lambda: None)
    rc, out, err = run(["engine", "--A", "1", "--B", "0", "--runs", "1", "--warmup", "0", "--threads", "1"], capsys)
    assert rc == 0, err
    assert "generated (no shared sample)" in out and "make_snake_arm" in out
    assert "agreement, device vs C++ reference" in out and ": OK" in out
    assert "N = (2*1+1)(2*0+1) = 3" in out and "cpu reference, 1 thread" in out


def test_agreement_budget():
    rng = np.random.default_rng(0)
    samples = rng.integers(50, 100, (3, 20)).astype(np.int32)
    ref = {"samples": samples, "inliers": samples // 2, "mean_distance": rng.random((3, 20)).astype(np.float32),
           "best": np.array([1, 2, -1], np.int32)}
    same = bench.agreement(ref, {k: v.copy() for k, v in ref.items()})
    assert same["ok"] and same["diff_samples"] == 0 and same["compared"] == 60
    off = {k: v.copy() for k, v in ref.items()}
    off["inliers"][0, :] += 5  # 100 inliers differ: far beyond 0.1% of ~4500 samples
    bad = bench.agreement(ref, off)
    assert not bad["ok"] and bad["diff_inliers"] == 100


def test_bad_arguments_are_one_line_errors(capsys):
    with pytest.raises(SystemExit):
        cli.main(["bench", "engine", "--runs", "0"])
    assert "must be at least 1" in capsys.readouterr().err
    rc, out, err = run(["engine", "--sequence", "/nonexistent/seq"], capsys)
    assert rc == 2 and "/nonexistent/seq" in err


def test_bench_accuracy_pairs_a_configuration_with_a_baseline(tmp_path, capsys):
    cache = str(tmp_path / "set")
    rc, out, err = run(["accuracy", "--sequences", "2", "--frames", "4", "--seed", "7", "--cache", cache,
                        "--baseline", "defaults"], capsys)
    assert rc == 0, err
    # The defaults against themselves: the same figures, pair by pair.
    assert "paired against the baseline: +0.0 points" in out and "better on 0, worse on 0 of 2" in out, out
    plain = bench.bench_accuracy(2, 4, 7, cache=cache)
    strict = tmp_path / "strict.json"
    strict.write_text(json.dumps({"states": {"max_score_px": 0.5}}))
    r = bench.bench_accuracy(2, 4, 7, config=str(strict), cache=cache, baseline="defaults")
    assert [row["baseline_success"] for row in r["rows"]] == [row["success"] for row in plain["rows"]]
    d = [row["success"] - row["baseline_success"] for row in r["rows"]]
    assert r["paired"]["n"] == 2 and r["paired"]["mean"] == pytest.approx(np.mean(d))
    assert r["paired"]["stderr"] == pytest.approx(np.std(d, ddof=1) / np.sqrt(2))
    assert r["paired"]["better"] == sum(x > 0 for x in d) and r["paired"]["worse"] == sum(x < 0 for x in d)
    assert "baseline_success" not in plain["rows"][0] and "paired" not in plain


def test_perturbed_copy_moves_the_geometry_by_rounding_only(sample_dir, tmp_path):
    from linktrack.bench import spread
    import linktrack
    copy = spread.perturbed_copy(sample_dir, 1.3, str(tmp_path / "copy"))
    a, b = linktrack.Sequence.open(sample_dir), linktrack.Sequence.open(copy)
    assert b.frames == a.frames and b.arm.link_names == a.arm.link_names
    moved = False  # f = 1.3 is not a power of 2: some vertices round differently
    for la, lb in zip(a.arm.links, b.arm.links):
        va, vb = np.asarray(la.mesh.vertices, float), np.asarray(lb.mesh.vertices, float)
        assert lb.scale == pytest.approx(1 / 1.3)
        assert np.abs(va - vb).max() <= 1e-6 * np.abs(va).max()
        moved = moved or not np.array_equal(va, vb)
        np.testing.assert_array_equal(la.proximal, lb.proximal)
    assert moved
    np.testing.assert_array_equal(b.image(5), a.image(5))
    np.testing.assert_array_equal(b.camera_poses, a.camera_poses)


def test_bench_spread_on_a_short_sequence(tmp_path, capsys):
    from linktrack import synth
    seq = str(tmp_path / "seq")
    synth.generate(seq, frames=4, width=320, height=240, seed=2, progress=False, arm_model="cone")
    rc, out, err = run(["spread", "--sequence", seq, "--runs", "2", "--baseline", "defaults"], capsys)
    assert rc == 0, err
    assert "   1.0" in out and "   1.1" in out
    assert "in-view success: mean" in out and "range" in out and "paired against the baseline: +0.0 points" in out
    assert "in-view link-frames failing in at least half of the runs:" in out


def test_spread_lists_the_link_frames_that_fail_alike():
    """bench spread's census: per link, the frames failing in at least so many runs, as ranges, with
    the range of run counts; links in the order of their first frame; frames below the bar left out."""
    from linktrack.bench.spread import failing_link_frames
    failures = [{"link": "link7", "frame": 53, "runs": 8}, {"link": "link6", "frame": 52, "runs": 8},
                {"link": "link6", "frame": 53, "runs": 7}, {"link": "link6", "frame": 55, "runs": 8},
                {"link": "link7", "frame": 54, "runs": 8}, {"link": "link4", "frame": 37, "runs": 2}]
    assert failing_link_frames(failures, 8, 4) == ["link6: frames 52-53, 55 (7-8 of 8 runs)",
                                                   "link7: frames 53-54 (8 of 8 runs)"]
    assert failing_link_frames(failures, 8, 2)[0] == "link4: frame 37 (2 of 8 runs)"
    assert failing_link_frames(failures, 8, 9) == []
