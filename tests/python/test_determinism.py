"""The same inputs on the same device give the same output, byte for byte, run after run; two trackers in two
threads of one process give what they give one after the other, and really run at the same time (the bindings
release the GIL in Tracker.step). On lavapipe and on the C++ reference ("cpu")."""
from __future__ import annotations

import filecmp
import os
import threading
import time

import numpy as np
import pytest

import linktrack
from linktrack import synth
from linktrack.tracking_writer import output_files

DEVICES = [None, "cpu"]  # the default Vulkan device (lavapipe here) and the C++ reference


@pytest.fixture(scope="module")
def seq_dir(tmp_path_factory) -> str:
    out = str(tmp_path_factory.mktemp("det") / "basic")
    synth.generate(out, frames=12, width=320, height=240, seed=5, progress=False)
    return out


def _config(device):
    return None if device is None else {"device": device}


@pytest.mark.parametrize("device", DEVICES, ids=["vulkan", "cpu"])
def test_same_inputs_give_byte_identical_outputs(seq_dir, tmp_path, device):
    outs = [str(tmp_path / f"run{k}") for k in range(2)]
    for out in outs:
        linktrack.track_sequence(seq_dir, out_dir=out, config=_config(device))
    names = linktrack.Sequence.open(seq_dir).arm.link_names
    compared = [f for f in output_files(names) if f != "timings.csv"]  # timings are the clock's
    match, mismatch, errors = filecmp.cmpfiles(outs[0], outs[1], compared, shallow=False)
    assert not mismatch and not errors and len(match) == len(compared), (mismatch, errors)


def _track_frames(seq, device, log=None):
    """Poses (frames, links, 4, 4) and states of one tracker over the whole sequence; `log` gets (start, end)
    of each step."""
    tracker = linktrack.Tracker(seq.arm, seq.camera, _config(device))
    tracker.reset(seq.initial_poses, 0, seq.fps)
    poses, states = [], []
    for i in range(seq.frames):
        image = seq.image(i)
        t0 = time.perf_counter()
        step = tracker.step(image, seq.camera_poses[i])
        if log is not None:
            log.append((t0, time.perf_counter()))
        poses.append(step["poses"])
        states.append(list(step["states"]))
    return np.array(poses), states


@pytest.mark.parametrize("device", DEVICES, ids=["vulkan", "cpu"])
def test_two_threads_give_the_results_of_one_after_the_other(seq_dir, device):
    seq = linktrack.Sequence.open(seq_dir)
    alone = [_track_frames(seq, device) for _ in range(2)]
    results, logs, errors = [None, None], [[], []], []

    def work(k):
        try:
            results[k] = _track_frames(seq, device, logs[k])
        except BaseException as e:  # noqa: BLE001 - reported by the main thread
            errors.append(e)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    for k in range(2):
        np.testing.assert_array_equal(results[k][0], alone[k][0])
        assert results[k][1] == alone[k][1]
    # The steps of the two threads overlap in time: step() does not hold the GIL while it works.
    overlap = sum(max(0.0, min(a1, b1) - max(a0, b0)) for a0, a1 in logs[0] for b0, b1 in logs[1])
    assert overlap > 0.1 * sum(b - a for a, b in logs[0]), overlap
