"""The tracker end to end on short synthetic sequences: the whole loop against the ground truth (and
against the constant-pose baseline, so a tracker that stands still fails), loss detection and
recovery when the arm vanishes and comes back, unusable frames, the Python API's shapes and
errors, and ``linktrack track`` on sequences and videos.

Filling and refinement on their own are tested in C++ (topology_test.cpp, refine_test.cpp); the
configuration's JSON round trip and the rig suggestion in tracker_test.cpp.

The tolerances below were measured on the tracker at three commits: 5b66014 (the first loop),
161d21c (colour edges, orientation-weighted chain fit, a deterministic refinement budget) and
0194c6d (occlusion by the other links); the figures are in the comments, in that order. The
tracker's accuracy is being improved: tighten them when it is.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import linktrack
from linktrack import _core
from linktrack import synth
from linktrack import tracking

pytestmark = pytest.mark.skipif(not hasattr(linktrack, "Renderer"), reason="this build has no linktrack.Renderer")

STATES = {"tracked", "filled", "lost"}
FIRST_LINKS = 4  # the base side of the 8-link arm: links 0-3, in view at every frame of a basic sequence


# --------------------------------------------------------------------------
# Sequences (generated once per module)

def _smooth_background(path: str, width: int, height: int) -> str:
    """A photo without edges (a soft sky-like gradient) for static_background: no clutter at all."""
    img = np.zeros((height, width, 3), np.uint8)
    img[..., 0] = np.linspace(150, 200, width, dtype=np.float32)[None, :].astype(np.uint8)
    img[..., 1] = np.linspace(165, 185, height, dtype=np.float32)[:, None].astype(np.uint8)
    img[..., 2] = 220
    Image.fromarray(img).save(path)
    return path


def _generate_with_twin(out_dir: str, **options) -> tuple[str, str]:
    """A sequence and its twin without the arm: the same scene, camera, light and sensor noise.

    The twin is synth's own output for a copy of the arm whose meshes are scaled to 1e-4 (10 um
    links draw nothing), so its joint motion, rig trajectory and environment -- which depend on
    the joints' points and the seed, not on the meshes -- are the same.
    """
    synth.generate(out_dir, progress=False, cone_motion=True, **options)
    ghost_arm = out_dir + "-ghost-arm"
    shutil.copytree(os.path.join(out_dir, "arm"), ghost_arm)
    with open(os.path.join(ghost_arm, "arm.json")) as fh:
        arm = json.load(fh)
    for link in arm["links"]:
        link["scale"] = 1e-4
    with open(os.path.join(ghost_arm, "arm.json"), "w") as fh:
        json.dump(arm, fh)
    twin = out_dir + "-without-arm"
    synth.generate(twin, arm=ghost_arm, progress=False, **options)
    a, b = linktrack.Sequence.open(out_dir), linktrack.Sequence.open(twin)
    np.testing.assert_array_equal(a.camera_poses, b.camera_poses)
    for name in a.arm.link_names:
        np.testing.assert_array_equal(a.ground_truth[name], b.ground_truth[name])
    # Only the arm's pixels differ (a few percent of the image).
    changed = np.mean(np.any(a.image(0) != b.image(0), axis=-1))
    assert 0.005 < changed < 0.2, changed
    return out_dir, twin


@pytest.fixture(scope="module")
def loop_seq(tmp_path_factory) -> str:
    """640 x 480 (fx 280), 30 frames of 'basic': the accuracy check. At 320 x 240 the arm's tubes are
    about 10 px wide and the tracker does not beat the constant baseline on the base links of a
    30-frame sequence (seed 3: links 2-3 at 14.4 and 17.1 mm median against 10.5 and 9.8 mm)."""
    out = str(tmp_path_factory.mktemp("loop") / "basic")
    synth.generate(out, frames=30, width=640, height=480, seed=1, progress=False, cone_motion=True)
    return out


@pytest.fixture(scope="module")
def loop_run(loop_seq, tmp_path_factory):
    out = str(tmp_path_factory.mktemp("loop-out") / "track")
    return linktrack.track_sequence(loop_seq, out), out


@pytest.fixture(scope="module")
def small_seq(tmp_path_factory) -> str:
    """320 x 240, 8 frames of 'basic': API, bad frames and the command line."""
    out = str(tmp_path_factory.mktemp("small") / "basic")
    synth.generate(out, frames=8, width=320, height=240, seed=2, progress=False, cone_motion=True)
    return out


@pytest.fixture(scope="module")
def plain_pair(tmp_path_factory):
    """320 x 240, 40 frames over an edge-free background, and its twin without the arm."""
    d = tmp_path_factory.mktemp("plain")
    bg = _smooth_background(str(d / "sky.png"), 320, 240)
    return _generate_with_twin(str(d / "seq"), frames=40, width=320, height=240, seed=1, background=bg,
                               static_background=True)


@pytest.fixture(scope="module")
def fast_pair(tmp_path_factory):
    """As plain_pair with joint motion three times faster: the arm moves far while it is gone."""
    d = tmp_path_factory.mktemp("fast")
    bg = _smooth_background(str(d / "sky.png"), 320, 240)
    return _generate_with_twin(str(d / "seq"), frames=40, width=320, height=240, seed=1, background=bg,
                               static_background=True, scenario="fast")


@pytest.fixture(scope="module")
def textured_pair(tmp_path_factory):
    """320 x 240, 32 frames of 'basic' (photo walls, gravel ground), and its twin without the arm."""
    return _generate_with_twin(str(tmp_path_factory.mktemp("textured") / "seq"), frames=32, width=320, height=240,
                               seed=3)


def _link_errors_mm(seq, poses: np.ndarray, frame: int) -> np.ndarray:
    """Translation error (mm) of every link at one frame: (n,)."""
    gt = seq.ground_truth
    return np.array([1000 * np.linalg.norm(poses[i][:3, 3] - gt[n][frame][:3, 3])
                     for i, n in enumerate(seq.arm.link_names)])


# --------------------------------------------------------------------------
# The whole loop

# Links 0-3 of the loop sequence, every frame (5b66014 / 161d21c / 0194c6d; constant baseline):
#   translation  median 4.7 / 5.2 / 3.1 mm,  max 9.1 / 9.3 / 8.6 mm;   baseline 11.1 and 72.8 mm
#   rotation     median 3.9 / 4.3 / 4.6 deg, max 15.8 / 7.7 / 8.1 deg; baseline 6.9 and 35.7 deg
#   axis         max 7.2 / 7.6 / 8.1 deg;                              baseline 35.6 deg
# (5b66014 is not deterministic: its refinement has a wall-clock budget; its figures vary by a few tenths.)
# Over seeds 0-5 the worst frame was 14.9 mm and 21.3 deg (rotation), so the limits leave about 2x
# margin on this seed while the baseline exceeds every maximum.
T_MEDIAN_MM, T_MAX_MM = 10.0, 20.0
ROT_MEDIAN_DEG, ROT_MAX_DEG = 10.0, 25.0
AXIS_MAX_DEG = 15.0


def _first_links_figures(result: dict) -> dict:
    names = list(result["links"])[:FIRST_LINKS]
    pooled = {k: np.concatenate([result["per_frame"][n][k] for n in names]) for k in ("t_mm", "rot_deg", "axis_deg")}
    return {
        "t_median_mm": float(np.median(pooled["t_mm"])), "t_max_mm": float(np.max(pooled["t_mm"])),
        "t_mean_mm": float(np.mean(pooled["t_mm"])),
        "rot_median_deg": float(np.median(pooled["rot_deg"])), "rot_max_deg": float(np.max(pooled["rot_deg"])),
        "axis_max_deg": float(np.max(pooled["axis_deg"])),
    }


def _violations(fig: dict) -> list:
    limits = {"t_median_mm": T_MEDIAN_MM, "t_max_mm": T_MAX_MM, "rot_median_deg": ROT_MEDIAN_DEG,
              "rot_max_deg": ROT_MAX_DEG, "axis_max_deg": AXIS_MAX_DEG}
    return [f"{k} {fig[k]:.1f} > {v}" for k, v in limits.items() if fig[k] > v]


def test_whole_loop_output_is_complete(loop_seq, loop_run):
    result, out = loop_run
    seq = linktrack.Sequence.open(loop_seq)
    names, F = seq.arm.link_names, seq.frames
    assert result["frames"] == list(range(F))
    for n in names:
        assert result["poses"][n].shape == (F, 4, 4)
        assert set(result["states"][n]) <= STATES
    raw = linktrack.read_tracking_output(out, seq.fps)
    assert set(raw["poses"]) == set(names)
    for n in names:
        assert sorted(raw["poses"][n]) == list(range(F)), n
        np.testing.assert_allclose(raw["poses"][n][F - 1], result["poses"][n][F - 1], atol=1e-6)
    assert len(raw["status"]) == F * len(names)
    assert {row[2] for row in raw["status"]} <= STATES
    r = linktrack.evaluate(seq, out)
    assert r["overall"]["all"]["n"] == F * len(names)
    assert r["overall"]["all"]["missing"] == 0


def test_whole_loop_first_links_within_tolerance(loop_seq, loop_run):
    _, out = loop_run
    seq = linktrack.Sequence.open(loop_seq)
    r = linktrack.evaluate(seq, out)
    fig = _first_links_figures(r)
    print("tracker, links 0-3:", {k: round(v, 2) for k, v in fig.items()})
    assert not _violations(fig), _violations(fig)
    # The base side is in view: it is found in the image, not filled.
    for n in seq.arm.link_names[:FIRST_LINKS]:
        assert r["links"][n]["in_view_frames"] == seq.frames
        assert r["links"][n]["states"]["tracked"] >= 0.9 * seq.frames, (n, r["links"][n]["states"])


def test_whole_loop_beats_the_constant_baseline(loop_seq, loop_run):
    """The same check fails for a tracker that returns the initial poses."""
    _, out = loop_run
    r = linktrack.evaluate(loop_seq, out)
    b = linktrack.evaluate_baseline(loop_seq, "constant")
    fig, base = _first_links_figures(r), _first_links_figures(b)
    print("constant baseline, links 0-3:", {k: round(v, 2) for k, v in base.items()})
    assert _violations(base), "the constant baseline passes the tolerance: the sequence cannot tell a tracker"
    # Measured: mean 5.0 / 4.8 / 3.8 mm against 19.8 mm; max 9.1 / 9.3 / 8.6 mm against 72.8 mm.
    assert fig["t_mean_mm"] < 0.5 * base["t_mean_mm"], (fig, base)
    assert fig["t_max_mm"] < 0.5 * base["t_max_mm"], (fig, base)
    # The whole arm, in view: ADD success 0.68 / 0.64 / 0.61 against 0.26 for the baseline.
    assert r["overall"]["success"] > b["overall"]["success"] + 0.2, (r["overall"]["success"], b["overall"]["success"])


# --------------------------------------------------------------------------
# Re-acquisition

def _swung(seq, link: int, angle_deg: float, poses=None, camera_axis=(0.0, 0.0, 1.0)) -> np.ndarray:
    """The initial poses (or `poses`) with `link` and everything below it turned by angle_deg about its
    proximal joint, about an axis of the camera at frame 0 (by default its optical axis, so the swing
    shows in the image)."""
    names = seq.arm.link_names
    poses = np.array([seq.initial_poses[n] for n in names]) if poses is None else poses.copy()
    T_wc = seq.camera_poses[0]
    axis = T_wc[:3, :3] @ np.asarray(camera_axis, float)
    a = np.radians(angle_deg)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K
    pivot = poses[link][:3, :3] @ np.asarray(seq.arm.links[link].proximal) + poses[link][:3, 3]
    for k in range(link, len(names)):  # the sample-like chain: every later link hangs from this one
        poses[k][:3, :3] = R @ poses[k][:3, :3]
        poses[k][:3, 3] = R @ (poses[k][:3, 3] - pivot) + pivot
    return poses


def test_a_link_started_off_its_edges_is_found_again(loop_seq):
    """Link 3 and what hangs below it start 30 degrees off: re-acquisition (its joint cone from link 2,
    scored against the image) puts it back within a few frames; without it the chain fit, local,
    leaves it off. Measured: 2.2 mm at frame 0, then 1.7-4.4 mm; without, 22-28 mm over 12 frames
    (before reacquire_descend: 21.0 mm at frame 0, then 0.8-3.6 mm)."""
    seq = linktrack.Sequence.open(loop_seq)
    start = _swung(seq, 3, -30.0)
    errors = {}
    for on in (True, False):
        tracker = linktrack.Tracker(seq.arm, seq.camera, {"reacquire": {"enabled": on}})
        tracker.reset(start, 0, seq.fps)
        errors[on] = [_link_errors_mm(seq, tracker.step(seq.image(f), seq.camera_poses[f])["poses"], f)[3]
                      for f in range(12)]
    print("link 3 error (mm), with re-acquisition:", np.round(errors[True], 1))
    print("without:", np.round(errors[False], 1))
    assert errors[False][0] > 15.0, "the swing should start the link well off"
    assert max(errors[True][3:]) < 8.0, errors[True]
    assert min(errors[False][3:]) > 2 * max(errors[True][3:]), errors[False]


def test_a_link_found_again_re_aims_what_hangs_from_it(loop_seq):
    """Link 3 starts 30 degrees off and link 4 a further 40 degrees, folded against it. Swinging link 3
    back carries link 4 folded, and that trial loses; with reacquire_descend link 4 takes the best of
    its own cone from the swung link 3 first. Measured (frames 0-6, with the chain fit's edge search):
    link 4 26.5, then 2.2-3.2 mm with it; 34-39 mm for four frames without it (then 8.1, 2.7, 2.3 mm;
    before the edge search it stayed 33-44 mm off for all seven)."""
    seq = linktrack.Sequence.open(loop_seq)
    start = _swung(seq, 4, -40.0, _swung(seq, 3, -30.0))
    errors = {}
    for on in (True, False):
        tracker = linktrack.Tracker(seq.arm, seq.camera, {"reacquire": {"descend": on}})
        tracker.reset(start, 0, seq.fps)
        errors[on] = np.array([_link_errors_mm(seq, tracker.step(seq.image(f), seq.camera_poses[f])["poses"], f)
                               for f in range(7)])
    print("links 3, 4 error (mm), descending:", np.round(errors[True][:, 3:5].T, 1))
    print("without:", np.round(errors[False][:, 3:5].T, 1))
    assert errors[True][2:, 3:5].max() < 8.0, errors[True][:, 3:5]
    assert errors[False][1:4, 4].min() > 5 * errors[True][1:4, 4].max(), errors[False][:, 4]


def test_a_link_found_again_is_not_held_back_by_what_hangs_out_of_the_image(loop_seq):
    """The loop sequence seen through the top 300 rows only: links 0-2 in the image, link 3 partly,
    links 4-7 below it. Link 2 and what hangs from it start 30 degrees off about the camera's x axis,
    so the subtree, out of the image, hangs farther from the camera than it does at the truth.
    Re-acquisition's trial weighs each link by its template's size at the guess; weighed by its own
    size, the subtree's out-of-view samples, more at the truth, made the trial lose. Measured: link 2
    at 1.2 mm at frame 0 (1.2-4.2 mm over crops of 260-340 rows), at most 1.9 mm over frames 0-3; with
    each link weighed by its own size 13.8 mm at frame 0 (9.1-13.8 mm over those crops) and 4.4-11.3 mm
    after. Through the whole image, where nothing hangs out of view, both gave the same poses."""
    seq = linktrack.Sequence.open(loop_seq)
    rows = 300
    camera = linktrack.Camera(seq.camera.K, list(seq.camera.dist), seq.camera.width, rows)
    start = _swung(seq, 2, 30.0, camera_axis=(1.0, 0.0, 0.0))
    assert _link_errors_mm(seq, start, 0)[2] > 20.0, "the swing should start link 2 well off"
    tracker = linktrack.Tracker(seq.arm, camera)
    tracker.reset(start, 0, seq.fps)
    errors = []
    for f in range(4):
        s = tracker.step(np.ascontiguousarray(seq.image(f)[:rows]), seq.camera_poses[f])
        errors.append(_link_errors_mm(seq, s["poses"], f)[2])
    print("link 2 error (mm), frames 0-3:", np.round(errors, 1))
    assert errors[0] < 6.0, errors
    assert max(errors) < 8.0, errors


# --------------------------------------------------------------------------
# Loss detection and recovery

GAP = (10, 22)  # frames [10, 22) show the scene without the arm (0.4 s at 30 fps)

# Frames 25-39 (5b66014 / 161d21c / 0194c6d). plain_pair: links 0-3 at most 29.1 / 21.6 / 25.9 mm
# (before the gap 14.0 / 18.1 / 19.0 mm), the arm's median 20.4 / 10.3 / 13.3 mm. Black frames over
# the gap: 56.6 / 24.2 / 31.8 mm and 44.2 / 12.6 / 15.2 mm (5b66014 fails); without a gap 17.3 / 16.4 /
# 19.2 mm and 16.3 / 11.1 / 8.0 mm. No recovery (fast_pair, 0194c6d): 99 mm and 66 mm. The poses at the
# end of the gap: the arm's median 40-50 mm.
RECOVERED_MAX_MM, RECOVERED_MEDIAN_MM = 45.0, 25.0


def _vanish_run(pair, config=None) -> dict:
    """Tracks a sequence whose frames GAP come from its twin without the arm; returns per-frame records."""
    seq, twin = (linktrack.Sequence.open(p) for p in pair)
    tracker = linktrack.Tracker(seq.arm, seq.camera, config)
    tracker.reset(seq.initial_poses, 0, seq.fps)
    steps, errors = [], []
    for f in range(seq.frames):
        image = twin.image(f) if GAP[0] <= f < GAP[1] else seq.image(f)
        s = tracker.step(image, seq.camera_poses[f])
        steps.append(s)
        errors.append(_link_errors_mm(seq, s["poses"], f))
    return {"seq": seq, "steps": steps, "errors": np.array(errors)}


def _check_vanish_and_recovery(run: dict) -> None:
    steps, errors = run["steps"], run["errors"]
    a, b = GAP
    n = len(steps[0]["states"])
    for f in range(a):  # before: the base side is found
        assert steps[f]["states"][:FIRST_LINKS] == ["tracked"] * FIRST_LINKS, (f, steps[f]["states"])
    for f in range(a, b):  # gone: nothing is tracked, the frame is usable and the recovery search runs
        s = steps[f]
        assert s["frame_ok"], (f, s["problem"])
        assert "tracked" not in s["states"], (f, s["states"], np.round(s["scores"], 2), s["inliers"])
        assert s["recovered"], f
    # lost_after_s = 0.2 s (6 frames): filled first, lost at the end of the gap.
    assert steps[a]["states"] == ["filled"] * n, steps[a]["states"]
    assert steps[b - 1]["states"] == ["lost"] * n, steps[b - 1]["states"]
    # Back: the base side is tracked again within 3 frames and stays so.
    for f in range(b + 3, len(steps)):
        assert steps[f]["states"][:FIRST_LINKS] == ["tracked"] * FIRST_LINKS, (f, steps[f]["states"])
        assert not steps[f]["recovered"], f
    # ... and near the truth: links 0-3 under RECOVERED_MAX_MM at every frame from the third one back,
    # the whole arm's median under RECOVERED_MEDIAN_MM.
    after = errors[b + 3:]
    assert after[:, :FIRST_LINKS].max() < RECOVERED_MAX_MM, np.round(after[:, :FIRST_LINKS].max(0), 1)
    assert np.median(after) < RECOVERED_MEDIAN_MM, np.round(np.median(after, 0), 1)


def test_arm_vanishes_and_comes_back(plain_pair):
    # At this speed the arm is found again by the chain fit started at the prediction: the same run with
    # grid and recovery_grid A = B = 0 gives the same poses, bit for bit (see the fast variant below).
    run = _vanish_run(plain_pair, {"states": {"lost_after_s": 0.2}})
    _check_vanish_and_recovery(run)
    # Filled links compose their parents' rotations frame after frame: the round-off must not build up
    # (it did, along the chain, until the rotations blew up over a 90-frame sequence).
    R = np.array([s["poses"] for s in run["steps"]])[..., :3, :3]
    drift = np.abs(np.einsum("...ji,...jk->...ik", R, R) - np.eye(3)).max()
    assert drift < 1e-12, drift


def test_oriented_state_test_skips_thin_tubes(plain_pair):
    """At 320x240 the tubes are 12-18 px wide and a true pose fails the oriented test (min_oriented_ratio);
    below oriented_min_width_px it is not applied. Measured over the frames with the arm in view: 97-100 %
    of the link-frames tracked with the width test, 31-38 % when it applies to every width; the arm's
    median error after it came back 6.5 mm and 9.4 mm (51 mm before untracked links kept their joints in
    the prediction: the arm, hardly tracked, drifted with the filling's motion)."""
    tracked, medians = {}, {}
    for width in (None, 0.0):  # the default, then every width
        cfg = {"states": {"lost_after_s": 0.2} if width is None else {"lost_after_s": 0.2, "oriented_min_width_px": width}}
        run = _vanish_run(plain_pair, cfg)
        states = np.array([s["states"] for s in run["steps"]])
        seen = np.r_[0:GAP[0], GAP[1] + 3:len(states)]
        tracked[width] = float(np.mean(states[seen] == "tracked"))
        medians[width] = float(np.median(run["errors"][GAP[1] + 3:]))
    print("tracked share in view:", tracked, "the arm's median error after the gap (mm):", medians)
    assert tracked[None] > 0.9 and tracked[0.0] < 0.6, tracked
    assert medians[None] < RECOVERED_MEDIAN_MM, medians


@pytest.mark.xfail(strict=True, reason=(
    "tracker bug: the arm comes back 70-330 mm from where it vanished; on the first frame back the ordinary "
    "grid around the stale prediction already passes max_score_px / min_inlier_ratio, so the recovery "
    "search never runs on the returned arm (recovered False) and links 2-3 stay 60-100 mm off while "
    "'tracked'. With alignment 'chain' and start_from_grid false (the defaults) the grid's and the recovery "
    "grid's poses are not used at all (tracker.cpp step(): the chain fit starts from `predicted`)"))
def test_arm_vanishes_and_comes_back_elsewhere(fast_pair):
    run = _vanish_run(fast_pair, {"states": {"lost_after_s": 0.2}})
    _check_vanish_and_recovery(run)


@pytest.mark.xfail(strict=True, reason=(
    "tracker bug: over a textured background (photo walls, gravel) the arm's templates score 0.6-3.6 px "
    "with 75-160 inliers on clutter alone, within max_score_px / min_inlier_ratio, so every link stays "
    "'tracked' while the arm is gone (tracker.cpp match(): the acceptance test has no clutter baseline) "
    "and, the arm back, the links stay on the clutter (15-95 mm off, still 'tracked'): recovery never starts"))
def test_arm_vanishes_over_a_textured_background(textured_pair):
    run = _vanish_run(textured_pair, {"states": {"lost_after_s": 0.2}})
    _check_vanish_and_recovery(run)


def test_black_frames_keep_the_state_and_tracking_resumes(plain_pair):
    """Black frames in the middle: frame_ok False, no link tracked, the state frozen; then tracked again."""
    seq = linktrack.Sequence.open(plain_pair[0])
    tracker = linktrack.Tracker(seq.arm, seq.camera)
    tracker.reset(seq.initial_poses, 0, seq.fps)
    black = np.zeros((seq.camera.height, seq.camera.width, 3), np.uint8)
    a, b = GAP
    errors = []
    for f in range(seq.frames):
        if f == a:
            frozen = tracker.poses
        s = tracker.step(black if a <= f < b else seq.image(f), seq.camera_poses[f])
        if a <= f < b:
            assert not s["frame_ok"] and s["problem"], f
            assert "tracked" not in s["states"] and not np.any(s["inliers"]), f
            np.testing.assert_array_equal(tracker.poses, frozen)  # nothing moves while nothing is seen
        else:
            assert s["frame_ok"], f
            if f >= b + 1:
                assert s["states"][:FIRST_LINKS] == ["tracked"] * FIRST_LINKS, (f, s["states"])
        errors.append(_link_errors_mm(seq, s["poses"], f))
    after = np.array(errors[b + 3:])
    assert after[:, :FIRST_LINKS].max() < RECOVERED_MAX_MM, np.round(after[:, :FIRST_LINKS].max(0), 1)
    assert np.median(after) < RECOVERED_MEDIAN_MM, np.round(np.median(after, 0), 1)


# --------------------------------------------------------------------------
# Unusable frames

DETERMINISTIC = {"refine": {"time_budget_ms": 0}}  # no wall-clock budget: the same input, the same poses


@pytest.mark.parametrize("kind", ["black", "empty grey", "empty colour",
                                  "constant grey", "wrong size"])
def test_bad_frame_does_not_corrupt_the_state(small_seq, kind):
    seq = linktrack.Sequence.open(small_seq)
    H, W = seq.camera.height, seq.camera.width
    textured = np.random.default_rng(0).integers(0, 256, (100, 120, 3), dtype=np.uint8)
    bad = {"black": np.zeros((H, W, 3), np.uint8), "empty grey": np.zeros((0, 0), np.uint8),
           "empty colour": np.zeros((0, W, 3), np.uint8), "constant grey": np.full((H, W), 128, np.uint8),
           "wrong size": textured}[kind]
    with_bad, without = (linktrack.Tracker(seq.arm, seq.camera, DETERMINISTIC) for _ in range(2))
    for t in (with_bad, without):
        t.reset(seq.initial_poses, 0, seq.fps)
    for f in range(4):
        s1, s2 = with_bad.step(seq.image(f), seq.camera_poses[f]), without.step(seq.image(f), seq.camera_poses[f])
        np.testing.assert_array_equal(s1["poses"], s2["poses"])
    before = with_bad.poses
    s = with_bad.step(bad, seq.camera_poses[4])
    assert s["frame_ok"] is False and s["problem"], s["problem"]
    assert s["states"] == ["filled"] * len(seq.arm.link_names)
    assert s["poses"].shape == before.shape and np.all(np.isfinite(s["poses"]))
    np.testing.assert_array_equal(with_bad.poses, before)
    # The next good frame gives what it gives without the bad one in between.
    s1 = with_bad.step(seq.image(4), seq.camera_poses[4])
    s2 = without.step(seq.image(4), seq.camera_poses[4])
    assert s1["frame_ok"] and s1["states"] == s2["states"]
    np.testing.assert_allclose(s1["poses"], s2["poses"], atol=1e-9)
    assert s1["states"][0] == "tracked"


def test_bad_image_types_are_errors(small_seq):
    seq = linktrack.Sequence.open(small_seq)
    tracker = linktrack.Tracker(seq.arm, seq.camera)
    tracker.reset(seq.initial_poses, 0, seq.fps)
    image, T = seq.image(0), seq.camera_poses[0]
    with pytest.raises(linktrack.Error, match="uint8"):
        tracker.step(image.astype(np.float32), T)
    with pytest.raises(linktrack.Error, match=r"\(H, W, 3\)"):
        tracker.step(image[..., :2].copy(), T)
    with pytest.raises(linktrack.Error, match="T_world_camera"):
        tracker.step(image, np.eye(3))
    # Nothing was stepped: the state is the start posture (re-orthonormalised by reset).
    np.testing.assert_allclose(tracker.poses, np.stack([seq.initial_poses[n] for n in seq.arm.link_names]), atol=1e-9)
    assert tracker.step(image, T)["frame_ok"]


# --------------------------------------------------------------------------
# The Python API

def test_tracker_config_errors_name_the_key(small_seq, tmp_path):
    seq = linktrack.Sequence.open(small_seq)
    with pytest.raises(linktrack.Error, match="gird"):
        linktrack.Tracker(seq.arm, seq.camera, {"gird": {"A": 1}})
    with pytest.raises(linktrack.Error, match=r"refine\.alpah: unknown key"):
        linktrack.Tracker(seq.arm, seq.camera, {"refine": {"alpah": 1.0}})
    with pytest.raises(linktrack.Error, match=r"grid\.A: expected an integer"):
        linktrack.Tracker(seq.arm, seq.camera, '{"grid": {"A": "four"}}')
    with pytest.raises(linktrack.Error, match="config must be"):
        linktrack.Tracker(seq.arm, seq.camera, 5)
    with pytest.raises(FileNotFoundError, match="absent.json"):
        linktrack.Tracker(seq.arm, seq.camera, str(tmp_path / "absent.json"))
    path = tmp_path / "c.json"
    path.write_text('{"grid": {"A": 2, "B": 1}, "states": {"lost_after_s": 0.5}}')
    t = linktrack.Tracker(seq.arm, seq.camera, str(path))
    cfg = json.loads(t.config)
    assert cfg["grid"]["A"] == 2 and cfg["grid"]["B"] == 1 and cfg["states"]["lost_after_s"] == 0.5
    assert cfg["refine"] == json.loads(linktrack.default_tracker_config())["refine"]  # the rest: defaults


def test_default_config_is_valid_json_and_round_trips():
    text = linktrack.default_tracker_config()
    cfg = json.loads(text)
    for key in ("inlier_px", "grid", "edges", "engine", "prediction", "alignment", "reacquire", "refine", "states"):
        assert key in cfg
    assert "recovery" in cfg["grid"] and "lost_after_s" in cfg["states"]
    assert linktrack.check_tracker_config(text) == text
    assert linktrack.check_tracker_config(cfg) == text
    partial = json.loads(linktrack.check_tracker_config({"states": {"lost_after_s": 2.0}}))
    assert partial["states"]["lost_after_s"] == 2.0 and partial["grid"] == cfg["grid"]
    with pytest.raises(linktrack.Error, match=r"lost_after_s: renamed: this key is now states\.lost_after_s"):
        linktrack.check_tracker_config({"lost_after_s": 2.0})


def test_edges_about_the_arm_track_as_the_whole_image(loop_seq, loop_run):
    """edge_roi (on by default) looks for edges only about the arm's predicted image: inside that
    region the edges are the whole image's, so the tracking is the same (on this sequence, bit for
    bit; the bound leaves room for a decision flipped at the region's border)."""
    whole = linktrack.track_sequence(loop_seq, config={"edges": {"roi": False}})
    part = loop_run[0]
    names = whole["sequence"].arm.link_names
    same_state = np.mean([np.array(whole["states"][n]) == np.array(part["states"][n]) for n in names])
    moved_mm = [1000 * np.linalg.norm(np.array(whole["poses"][n])[:, :3, 3] - np.array(part["poses"][n])[:, :3, 3], axis=1)
                for n in names]
    assert same_state >= 0.95
    assert np.median(np.concatenate(moved_mm)) < 0.1


def test_align_chain_brings_a_swung_link_back(loop_seq):
    """The chain fit on its own, from Python: link 2 and what hangs from it swung 4 degrees off the
    ground truth come back to within a few millimetres, the links above stay, and bad shapes are
    errors naming the function."""
    seq = linktrack.Sequence.open(loop_seq)
    arm, names = seq.arm, seq.arm.link_names
    T_wc = seq.camera_poses[0]
    truth = np.stack([seq.ground_truth[n][0] for n in names])
    distance = linktrack.EdgeExtractor(seq.camera).process(seq.image(0))["distance"]
    engine = linktrack.TemplateEngine(arm, seq.camera, device="cpu")
    a = np.radians(4.0)
    R = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])  # the arm hangs along z
    start = truth.copy()
    joint = truth[2][:3, :3] @ np.asarray(arm.links[2].proximal) + truth[2][:3, 3]
    for k in range(2, len(names)):
        start[k][:3, :3] = R @ truth[k][:3, :3]
        start[k][:3, 3] = R @ (truth[k][:3, 3] - joint) + joint

    def tip_errors_mm(poses):
        return [1000 * np.linalg.norm(poses[k][:3, :3] @ np.asarray(arm.links[k].distal) + poses[k][:3, 3]
                                      - truth[k][:3, :3] @ np.asarray(arm.links[k].distal) - truth[k][:3, 3])
                for k in range(4)]

    before = tip_errors_mm(start)
    r = linktrack.align_chain(engine, arm, T_wc, distance, start)
    after = tip_errors_mm(r["poses"])
    floor = tip_errors_mm(linktrack.align_chain(engine, arm, T_wc, distance, truth)["poses"])  # from the truth
    assert before[2] > 5 and before[3] > 10
    assert after[2] < 0.6 * before[2] and after[3] < 0.4 * before[3], (before, after)
    assert max(abs(x - y) for x, y in zip(after, floor)) < 2.5, (after, floor)
    assert r["iterations"] >= 1 and len(r["link_scores"]) == len(names) and r["used"][2]
    with pytest.raises(linktrack.Error, match="align_chain: poses"):
        linktrack.align_chain(engine, arm, T_wc, distance, start[:, :3])
    with pytest.raises(linktrack.Error, match="align_chain: distance_image"):
        linktrack.align_chain(engine, arm, T_wc, distance[:10], start)
    with pytest.raises(linktrack.Error, match=r"align_chain: search_deg must be in \(0, 90\]"):
        linktrack.align_chain(engine, arm, T_wc, distance, start, search_deg=0.0)


def test_align_chain_edge_search_passes_edges_that_cross_the_contour(tmp_path):
    """Two plain tubes hanging in front of the camera, drawn dark on light, with strokes 10-14 px
    long across the lower tube's two sides, every 3 rows, out from each side and into the tube:
    any pixel off the outline is within 1.5 px of an edge that runs across it. From the lower tube
    swung 5 degrees (its tip 7.7 mm off), the distance-image fit stays where it starts (7.8 and 7.2
    mm: the strokes' pulls run along the contour, and the orientation check weights them down); the
    edge search passes the strokes along each sample's normal and comes back to the outline (1.7
    and 0.1 mm; from the truth itself 0.5 mm, the distance image's 1.0 mm). Over three other stroke
    draws: 7.1-9.8 mm against 0.7-1.4 mm."""
    from scipy.spatial import ConvexHull
    from skimage.draw import polygon
    arm = linktrack.Arm.from_json(linktrack.make_snake_arm(str(tmp_path / "arm"), n_links=2, housing=False,
                                                           fork=False, flange_diameter=0.031))
    W, H = 640, 480
    cam = linktrack.Camera(np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]]), width=W, height=H)

    def hanging(swing_deg):
        """Both links along +z from the mount, the second swung about its joint (about world y)."""
        poses, joint = [], np.asarray(arm.base_world)
        for k, link in enumerate(arm.links):
            a = np.radians(swing_deg if k == 1 else 0.0)
            T = np.eye(4)
            T[:3, :3] = [[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]]
            T[:3, 3] = joint - T[:3, :3] @ np.asarray(link.proximal)
            poses.append(T)
            joint = T[:3, :3] @ np.asarray(link.distal) + T[:3, 3]
        return np.stack(poses)

    truth = hanging(0.0)
    T_wc = np.eye(4)
    T_wc[:3, :3] = np.column_stack([[1, 0, 0], [0, 0, 1], [0, -1, 0]])  # looking along -y, image down = +z
    T_wc[:3, 3] = [0, 0.35, truth[1][2, 3] - 0.03]
    T_cw = np.linalg.inv(T_wc)
    engine = linktrack.TemplateEngine(arm, cam, device="cpu")
    img = np.full((H, W), 200, np.uint8)
    for k in range(2):
        px = engine.template(k, T_cw @ truth[k])["px"]
        hull = px[ConvexHull(px).vertices]
        img[polygon(hull[:, 1] + 0.5, hull[:, 0] + 0.5, img.shape)] = 70
    px = engine.template(1, T_cw @ truth[1])["px"]
    left, right = px[:, 0].min(), px[:, 0].max()
    rng = np.random.default_rng(0)
    for y in range(int(px[:, 1].min()) + 6, int(px[:, 1].max()) - 6, 3):
        for side in (left, right):
            for sign in (1, -1):  # out of the tube and into it
                x0, x1 = sorted((side, side + sign * (12 + rng.uniform(-2, 2))))
                run = img[y, int(round(x0)):int(round(x1)) + 1]
                run[:] = np.where(run > 128, 70, 200)
    e = linktrack.EdgeExtractor(cam, directions=True).process(np.repeat(img[..., None], 3, axis=2))

    def tip_mm(poses):
        link = arm.links[1]
        return 1000 * np.linalg.norm(poses[1][:3, :3] @ link.distal + poses[1][:3, 3]
                                     - truth[1][:3, :3] @ link.distal - truth[1][:3, 3])

    def fit(start, search):
        return tip_mm(linktrack.align_chain(engine, arm, T_wc, e["distance"], start, edges=e["edges"],
                                            direction=e["direction"], edge_search=search)["poses"])

    plain = {}
    for swing in (5.0, -5.0):
        start = hanging(swing)
        assert tip_mm(start) > 7
        plain[swing], searched = fit(start, False), fit(start, True)
        assert plain[swing] > 6 and searched < 2.5, (swing, plain[swing], searched)
    assert fit(truth, True) < 1.5 and fit(truth, False) < 1.5
    # Without the edge and direction images the search has nothing to look in: the distance image's fit.
    assert tip_mm(linktrack.align_chain(engine, arm, T_wc, e["distance"], hanging(5.0), edge_search=True)["poses"]) \
        == pytest.approx(plain[5.0])


def test_reset_checks_the_poses(small_seq):
    seq = linktrack.Sequence.open(small_seq)
    names = seq.arm.link_names
    tracker = linktrack.Tracker(seq.arm, seq.camera)
    stack = np.stack([seq.initial_poses[n] for n in names])
    with pytest.raises(linktrack.Error, match=f"{len(names) - 1} poses for an arm of {len(names)} links"):
        tracker.reset(stack[:-1])
    missing = dict(seq.initial_poses)
    del missing[names[3]]
    with pytest.raises(linktrack.Error, match=names[3]):
        tracker.reset(missing)
    with pytest.raises(linktrack.Error, match="fps"):
        tracker.reset(stack, 0, 0.0)
    tracker.reset(stack, 0, seq.fps)
    np.testing.assert_allclose(tracker.poses, stack, atol=1e-9)


def test_step_returns_what_the_docstring_says(small_seq):
    seq = linktrack.Sequence.open(small_seq)
    n = len(seq.arm.link_names)
    tracker = linktrack.Tracker(seq.arm, seq.camera)
    tracker.reset(seq.initial_poses, 3, seq.fps)
    s = tracker.step(seq.image(0), seq.camera_poses[0])
    assert s["frame"] == 3
    assert s["poses"].shape == (n, 4, 4) and s["poses"].dtype == np.float64
    np.testing.assert_allclose(s["poses"][:, 3], np.tile([0, 0, 0, 1.0], (n, 1)))
    assert isinstance(s["states"], list) and len(s["states"]) == n and set(s["states"]) <= STATES
    assert s["scores"].shape == (n,) and np.all(s["scores"] >= 0)
    assert s["inliers"].shape == (n,) and np.issubdtype(s["inliers"].dtype, np.integer)
    assert len(s["contours"]) == n and all(c.ndim == 2 and c.shape[1] == 2 for c in s["contours"])
    assert s["frame_ok"] is True and s["problem"] == "" and s["recovered"] is False
    assert set(s["rig"]) == {"ring_angle_deg", "pitch_deg", "in_view_fraction"}
    assert set(tracking.STAGES) <= set(s["timings"]) and s["timings"]["total_ms"] > 0
    np.testing.assert_array_equal(tracker.poses, s["poses"])
    assert s["states"][0] == "tracked"
    assert tracker.step(seq.image(1), seq.camera_poses[1])["frame"] == 4


# --------------------------------------------------------------------------
# linktrack track

def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "linktrack.cli", *args], capture_output=True, text=True,
                          env=dict(os.environ))


def _check_output_folder(out: str, names: list, frames: int) -> None:
    for n in names:
        with open(os.path.join(out, f"{n}.txt")) as fh:
            rows = [ln for ln in fh if ln.strip() and not ln.startswith("#")]
        assert len(rows) == frames and all(len(r.split()) == 8 for r in rows), n
    with open(os.path.join(out, "status.csv")) as fh:
        lines = fh.read().splitlines()
    assert lines[0] == "frame,link,state,score,inliers"
    assert len(lines) == 1 + frames * len(names)
    assert {ln.split(",")[2] for ln in lines[1:]} <= STATES
    with open(os.path.join(out, "rig.csv")) as fh:
        rig = fh.read().splitlines()
    assert rig[0] == "frame,ring_angle_deg,pitch_deg,in_view_fraction" and len(rig) == 1 + frames


def test_cli_track_sequence(small_seq, tmp_path):
    seq = linktrack.Sequence.open(small_seq)
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.md").write_text("mine")
    p = run_cli("track", small_seq, "--out", str(out), "--quiet")
    assert p.returncode == 0, p.stderr
    _check_output_folder(str(out), seq.arm.link_names, seq.frames)
    assert (out / "notes.md").read_text() == "mine"
    assert json.loads((out / "config.json").read_text()) == json.loads(linktrack.default_tracker_config())
    # Ground truth exists: the accuracy table follows.
    assert f"tracked {seq.frames} frames" in p.stdout
    assert "overall in view" in p.stdout
    for n in seq.arm.link_names:
        assert any(line.startswith(n) for line in p.stdout.splitlines()), n
    r = linktrack.evaluate(seq, str(out))
    assert r["overall"]["all"]["missing"] == 0


def test_cli_track_leaves_an_unrelated_txt_file_alone(small_seq, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    p = run_cli("track", small_seq, "--out", str(out), "--quiet", "--frames", "0:2")
    assert (out / "notes.txt").read_text() == "mine"
    assert p.returncode == 0, p.stderr


def test_cli_print_config(tmp_path):
    p = run_cli("track", "--print-config")
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == json.loads(linktrack.default_tracker_config())
    cfg = tmp_path / "c.json"
    cfg.write_text('{"states": {"min_tracked_links": 2}}')
    p = run_cli("track", "--print-config", "--config", str(cfg))
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["states"]["min_tracked_links"] == 2


def _bad_input(kind: str, small_seq: str, tmp: str) -> tuple[list, str]:
    """(arguments, text the message must hold) for a bad input of `kind`."""
    if kind == "missing sequence.json":
        return [os.path.join(tmp, "nowhere", "sequence.json")], "not found"
    if kind == "wrong format":
        bad = os.path.join(tmp, "badseq")
        shutil.copytree(small_seq, bad)
        path = os.path.join(bad, "sequence.json")
        with open(path) as fh:
            meta = json.load(fh)
        meta["format"] = "linkseq/9"
        with open(path, "w") as fh:
            json.dump(meta, fh)
        return [bad], "linkseq/1"
    if kind == "unknown config key":
        cfg = os.path.join(tmp, "typo.json")
        with open(cfg, "w") as fh:
            fh.write('{"refine": {"alpah": 1.0}}')
        return [small_seq, "--config", cfg], "refine.alpah: unknown key"
    if kind == "missing config":
        return [small_seq, "--config", os.path.join(tmp, "absent.json")], "absent.json"
    if kind == "no source":
        return [], "give a sequence folder"
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["missing sequence.json", "wrong format", "unknown config key", "missing config",
                                  "no source"])
def test_cli_track_bad_input(small_seq, tmp_path, kind):
    args, text = _bad_input(kind, small_seq, str(tmp_path))
    out = tmp_path / "out"
    p = run_cli("track", *args, "--out", str(out), "--quiet")
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert p.stderr.startswith("linktrack track: ") and text in p.stderr, p.stderr
    assert not out.exists()


def test_cli_track_missing_folder_fails_cleanly(tmp_path):
    p = run_cli("track", str(tmp_path / "nowhere"), "--out", str(tmp_path / "out"), "--quiet")
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr


def test_cli_track_missing_folder_is_named(tmp_path):
    missing = str(tmp_path / "nowhere")
    p = run_cli("track", missing, "--out", str(tmp_path / "out"), "--quiet")
    assert p.returncode == 2 and missing in p.stderr, p.stderr


def test_cli_track_video(small_seq, tmp_path):
    seq = linktrack.Sequence.open(small_seq)
    video = str(tmp_path / "clip.avi")
    frames = 6
    writer = _core.VideoWriter(video, seq.fps, seq.camera.width, seq.camera.height)
    for f in range(frames):
        writer.write(seq.image(f))
    writer.close()
    out = tmp_path / "out"
    p = run_cli("track", video, "--arm", os.path.join(small_seq, "arm", "arm.json"),
                "--calibration", os.path.join(small_seq, "sequence.json"),
                "--initial-poses", os.path.join(small_seq, "initial_link_poses.json"),
                "--camera-poses", os.path.join(small_seq, "camera_poses.txt"), "--out", str(out), "--quiet")
    assert p.returncode == 0, p.stderr
    assert f"tracked {frames} frames" in p.stdout
    _check_output_folder(str(out), seq.arm.link_names, frames)
    # MJPG frames track like the PNGs: measured link0 median 1.9 mm (161d21c) / 0.9 mm (0194c6d) from the truth.
    r = linktrack.evaluate(seq, str(out), predicted_frames_only=True)
    assert r["frames"] == frames and r["overall"]["all"]["missing"] == 0
    assert r["links"][seq.arm.link_names[0]]["t_median_mm"] < 5.0
