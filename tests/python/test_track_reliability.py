"""`linktrack track` against bad inputs and interruptions: every error one line naming the file or value, exit
1-125 before tracking where it can be seen before; a bad frame skipped and reported; the output written frame by
frame, whole after Ctrl-C (exit 130) and with no torn row after kill -9."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from PIL import Image

import linktrack
from linktrack import _core, synth
from linktrack.tracking_writer import TrackingWriter, output_files


def run_cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "linktrack.cli", *args], capture_output=True, text=True,
                          env=dict(os.environ), **kw)


def assert_one_line_error(p, *texts, code=2):
    assert p.returncode == code, (p.returncode, p.stdout, p.stderr)
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    for t in texts:
        assert t in lines[0], (t, lines[0])


@pytest.fixture(scope="module")
def small_seq(tmp_path_factory) -> str:
    """320 x 240, 8 frames of 'basic'."""
    out = str(tmp_path_factory.mktemp("small") / "basic")
    synth.generate(out, frames=8, width=320, height=240, seed=2, progress=False)
    return out


@pytest.fixture(scope="module")
def long_seq(tmp_path_factory) -> str:
    """320 x 240, 90 frames: long enough to stop mid-run."""
    out = str(tmp_path_factory.mktemp("long") / "basic")
    synth.generate(out, frames=90, width=320, height=240, seed=4, progress=False)
    return out


def copy_seq(src, tmp_path, name="seq"):
    dst = str(tmp_path / name)
    shutil.copytree(src, dst)
    return dst


def data_rows(path):
    with open(path) as f:
        return [ln for ln in f.read().splitlines() if ln and not ln.startswith("#")]


# --------------------------------------------------------------------------
# The output folder

def test_out_naming_a_file_fails_before_tracking(small_seq, tmp_path):
    f = tmp_path / "results.txt"
    f.write_text("keep me")
    p = run_cli("track", small_seq, "--out", str(f), "--quiet")
    assert_one_line_error(p, str(f), "not a folder")
    assert f.read_text() == "keep me"
    with pytest.raises(linktrack.Error, match="not a folder"):
        linktrack.track_sequence(small_seq, out_dir=str(f))


def test_out_inside_a_file_fails(small_seq, tmp_path):
    f = tmp_path / "results.txt"
    f.write_text("keep me")
    p = run_cli("track", small_seq, "--out", str(f / "sub"), "--quiet")
    assert_one_line_error(p, "is a file")


def test_earlier_output_is_kept_unless_overwrite(small_seq, tmp_path):
    out = tmp_path / "out"
    assert run_cli("track", small_seq, "--out", str(out), "--quiet", "--frames", "0:2").returncode == 0
    before = (out / "status.csv").read_text()
    (out / "notes.md").write_text("mine")
    p = run_cli("track", small_seq, "--out", str(out), "--quiet", "--frames", "0:3")
    assert_one_line_error(p, str(out), "already holds a tracking output", "--overwrite")
    assert (out / "status.csv").read_text() == before
    p = run_cli("track", small_seq, "--out", str(out), "--quiet", "--frames", "0:3", "--overwrite")
    assert p.returncode == 0, p.stderr
    assert len(data_rows(out / "link0.txt")) == 3
    assert (out / "notes.md").read_text() == "mine"


# --------------------------------------------------------------------------
# Bad frames: skipped, reported, the run goes on

def _check_all_frames(out, seq_dir, frames):
    seq = linktrack.Sequence.open(seq_dir)
    for n in seq.arm.link_names:
        assert len(data_rows(os.path.join(out, f"{n}.txt"))) == frames, n
    assert len(data_rows(os.path.join(out, "status.csv"))) == 1 + frames * seq.arm.num_links
    r = linktrack.read_tracking_output(out, seq.fps, seq.arm.link_names)
    assert all(len(v) == frames for v in r["poses"].values())


def test_missing_frames_are_skipped_and_reported(small_seq, tmp_path):
    seq = copy_seq(small_seq, tmp_path)
    for f in (0, 3, 4):
        os.remove(os.path.join(seq, "rgb", f"{f:06d}.png"))
    out = str(tmp_path / "out")
    p = run_cli("track", seq, "--out", out, "--quiet")
    assert p.returncode == 0, p.stderr
    _check_all_frames(out, seq, 8)
    assert "3 bad frames" in p.stdout
    for f in (0, 3, 4):
        assert f"frame {f}: " in p.stdout and f"{f:06d}.png: image not found" in p.stdout, p.stdout


def test_frame_of_another_size_is_reported_with_its_size(small_seq, tmp_path):
    seq = copy_seq(small_seq, tmp_path)
    Image.fromarray(np.full((80, 100, 3), 90, np.uint8)).save(os.path.join(seq, "rgb", "000005.png"))
    out = str(tmp_path / "out")
    p = run_cli("track", seq, "--out", out, "--quiet")
    assert p.returncode == 0, p.stderr
    _check_all_frames(out, seq, 8)
    assert "frame 5: " in p.stdout and "100x80" in p.stdout, p.stdout


def test_grey_and_corrupt_frames_do_not_stop_the_run(small_seq, tmp_path):
    seq = copy_seq(small_seq, tmp_path)
    path = os.path.join(seq, "rgb", "000002.png")
    Image.open(path).convert("L").save(path)  # one channel
    Image.fromarray(np.full((240, 320), 128, np.uint8)).save(os.path.join(seq, "rgb", "000003.png"))  # flat grey
    with open(os.path.join(seq, "rgb", "000006.png"), "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n not really")
    out = str(tmp_path / "out")
    p = run_cli("track", seq, "--out", out, "--quiet")
    assert p.returncode == 0, p.stderr
    _check_all_frames(out, seq, 8)
    assert "000006.png: image cannot be decoded" in p.stdout
    assert "frame 2: " not in p.stdout  # a grey image of the right size is tracked like any other


def test_first_frame_of_another_size_fails_before_tracking(small_seq, tmp_path):
    seq = copy_seq(small_seq, tmp_path)
    Image.fromarray(np.zeros((80, 100, 3), np.uint8)).save(os.path.join(seq, "rgb", "000000.png"))
    out = tmp_path / "out"
    p = run_cli("track", seq, "--out", str(out), "--quiet")
    assert_one_line_error(p, "000000.png", "100x80", "320x240")
    assert not out.exists()


# --------------------------------------------------------------------------
# Bad values and paths

@pytest.mark.parametrize("value, text", [("abc", "'abc'"), ("50:10", "reversed"), ("-3:5", "negative"),
                                         ("2:2", "empty"), ("0:500", "outside the sequence"),
                                         ("9:", "outside the sequence"), ("1:x", "'1:x'")])
def test_bad_frames_value(small_seq, tmp_path, value, text):
    p = run_cli("track", small_seq, "--out", str(tmp_path / "out"), "--quiet", f"--frames={value}")
    assert_one_line_error(p, value, text)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("option, value, text", [("--max-frames", "abc", "'abc'"), ("--max-frames", "0", "at least 1"),
                                                 ("--fps", "-5", "positive")])
def test_bad_number_is_one_line(small_seq, option, value, text):
    p = run_cli("track", small_seq, f"{option}={value}", "--quiet")
    assert_one_line_error(p, option, text)


def test_mesh_path_that_is_a_folder(small_seq, tmp_path):
    seq = copy_seq(small_seq, tmp_path)
    with open(os.path.join(seq, "arm", "arm.json")) as f:
        mesh = json.load(f)["links"][1]["mesh"]
    path = os.path.join(seq, "arm", mesh)
    os.remove(path)
    os.mkdir(path)
    p = run_cli("track", seq, "--out", str(tmp_path / "out"), "--quiet")
    assert_one_line_error(p, os.path.basename(mesh), "is a directory")


@pytest.mark.parametrize("option", ["--config", "--calibration", "--arm"])
def test_input_file_that_is_a_folder(small_seq, tmp_path, option):
    video = _write_video(small_seq, tmp_path, 2)
    p = run_cli("track", video, *_video_args(small_seq, **{option: str(tmp_path)}), "--quiet")
    assert_one_line_error(p, str(tmp_path), "is a directory")


# --------------------------------------------------------------------------
# Video input: the same rules

def _write_video(seq_dir, tmp_path, frames, name="clip.avi"):
    seq = linktrack.Sequence.open(seq_dir)
    video = str(tmp_path / name)
    writer = _core.VideoWriter(video, seq.fps, seq.camera.width, seq.camera.height)
    for f in range(frames):
        writer.write(seq.image(f))
    writer.close()
    return video


def _video_args(seq_dir, **over):
    a = {"--arm": os.path.join(seq_dir, "arm", "arm.json"), "--calibration": os.path.join(seq_dir, "sequence.json"),
         "--initial-poses": os.path.join(seq_dir, "initial_link_poses.json"),
         "--camera-poses": os.path.join(seq_dir, "camera_poses.txt")}
    a.update(over)
    return [x for kv in a.items() for x in kv]


def test_video_with_a_calibration_of_another_size(small_seq, tmp_path):
    video = _write_video(small_seq, tmp_path, 4)
    seq = linktrack.Sequence.open(small_seq)
    cal = tmp_path / "cal.json"
    K = seq.camera.K * 2
    K[2, 2] = 1
    cal.write_text(json.dumps({"width": 640, "height": 480, "K": K.tolist(), "dist": [0, 0, 0, 0, 0]}))
    out = tmp_path / "out"
    p = run_cli("track", video, *_video_args(small_seq, **{"--calibration": str(cal)}), "--out", str(out), "--quiet")
    assert_one_line_error(p, video, "320x240", "640x480")
    assert not out.exists()


def test_video_with_too_few_camera_poses(small_seq, tmp_path):
    video = _write_video(small_seq, tmp_path, 6)
    rows = open(os.path.join(small_seq, "camera_poses.txt")).read().splitlines()
    short = tmp_path / "short.txt"
    short.write_text("\n".join(rows[:2 + 4]) + "\n")  # 2 comment lines, 4 poses
    out = tmp_path / "out"
    p = run_cli("track", video, *_video_args(small_seq, **{"--camera-poses": str(short)}), "--out", str(out), "--quiet")
    assert_one_line_error(p, str(short), "4 camera poses for 6 frames", "no pose for frame 4")
    assert not out.exists()


# --------------------------------------------------------------------------
# Output that survives

def _start_and_wait(seq_dir, out, min_frames, extra=()):
    proc = subprocess.Popen([sys.executable, "-m", "linktrack.cli", "track", seq_dir, "--out", out, "--quiet", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    timings = os.path.join(out, "timings.csv")
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if os.path.exists(timings) and len(data_rows(timings)) > min_frames:
            return proc
        time.sleep(0.01)
    proc.kill()
    raise AssertionError(f"the run ended or stalled before {min_frames} frames: {proc.communicate()}")


def test_ctrl_c_keeps_the_frames_done(long_seq, tmp_path):
    out = str(tmp_path / "out")
    proc = _start_and_wait(long_seq, out, 3)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, (proc.returncode, stderr)
    assert "Traceback" not in stderr and len(stderr.strip().splitlines()) == 1, stderr
    seq = linktrack.Sequence.open(long_seq)
    n = len(data_rows(os.path.join(out, "rig.csv"))) - 1
    assert 3 <= n < seq.frames
    assert f"interrupted: {n} frames written" in stderr, stderr
    for name in seq.arm.link_names:
        assert len(data_rows(os.path.join(out, f"{name}.txt"))) == n, name
    assert len(data_rows(os.path.join(out, "status.csv"))) == 1 + n * seq.arm.num_links
    assert len(data_rows(os.path.join(out, "timings.csv"))) == 1 + n
    r = linktrack.read_tracking_output(out, seq.fps, seq.arm.link_names)
    assert all(sorted(v) == list(range(n)) for v in r["poses"].values())


def test_kill_9_leaves_no_torn_row(long_seq, tmp_path):
    out = str(tmp_path / "out")
    proc = _start_and_wait(long_seq, out, 2)
    time.sleep(0.05)
    proc.kill()
    proc.communicate(timeout=60)
    seq = linktrack.Sequence.open(long_seq)
    counts = []
    for name in output_files(seq.arm.link_names):
        with open(os.path.join(out, name)) as f:
            text = f.read()
        assert text.endswith("\n"), name
        if name.endswith(".txt"):
            rows = data_rows(os.path.join(out, name))
            assert all(len(r.split()) == 8 for r in rows), name
            counts.append(len(rows))
        elif name.endswith(".csv"):
            lines = text.splitlines()
            assert all(len(ln.split(",")) == len(lines[0].split(",")) for ln in lines), name
    # The files are written in turn: the last frame may be in some files only.
    assert max(counts) - min(counts) <= 1
    r = linktrack.read_tracking_output(out, seq.fps, seq.arm.link_names)
    assert min(len(v) for v in r["poses"].values()) >= 2


def test_writer_rows_match_the_shared_format(small_seq, tmp_path):
    """The writer's files read back through read_tracking_output, frame by frame as written."""
    res = linktrack.track_sequence(small_seq, frames=(0, 3))
    seq = res["sequence"]
    names = seq.arm.link_names
    out = str(tmp_path / "w")
    tracker_steps = []
    for i in range(3):
        tracker_steps.append({"poses": np.stack([res["poses"][n][i] for n in names]),
                              "states": [res["states"][n][i] for n in names],
                              "scores": [res["scores"][n][i] for n in names],
                              "inliers": [res["inliers"][n][i] for n in names],
                              "rig": res["rig"][i], "timings": res["timings"][i]})
    with TrackingWriter(out, names, seq.fps, linktrack.default_tracker_config()) as w:
        for i, step in enumerate(tracker_steps):
            w.add(i, step)
            assert len(data_rows(os.path.join(out, "link0.txt"))) == i + 1  # on disk at once
    r = linktrack.read_tracking_output(out, seq.fps, names)
    for n in names:
        np.testing.assert_allclose(np.stack([r["poses"][n][i] for i in range(3)]), res["poses"][n], atol=1e-8)
    assert sorted(os.listdir(out)) == sorted(output_files(names))
