"""linktrack bench soak: the sequence looped through one tracker, memory and latency at the start and the end.
A few hundred frames here (the long run is for the report); the figures are checked for being there and sane."""
from __future__ import annotations

import json

import pytest

from linktrack import cli
from linktrack.bench import soak as bench_soak


def test_soak_on_the_sample_reports_memory_and_latency(sample_dir, tmp_path, capsys):
    out = tmp_path / "soak.json"
    rc = cli.main(["bench", "soak", "--sequence", sample_dir, "--frames", "150", "--window", "50",
                   "--sample-every", "25", "--json", str(out), "--quiet"])
    text, err = capsys.readouterr()
    assert rc == 0, err
    assert "soak: 150 frames" in text and "60 frames looped" in text
    for field in ("first / last 50 frames", "resident memory after frame 50", "MiB per 1000 frames", "anonymous",
                  "open file descriptors", "Vulkan objects"):
        assert field in text, text
    r = json.loads(out.read_text())
    assert r["frames"] == 150 and r["window"] == 50
    assert [s["frame"] for s in r["samples"]] == [25, 50, 75, 100, 125, 150]
    assert r["rss_mib"]["warm"] > 10 and r["rss_mib"]["end"] > 10
    assert r["total_ms"]["first"] > 0 and r["wall_ms"]["last"] >= r["total_ms"]["last"] * 0.5
    # The loop goes past the end of the sequence: 150 frames of a 60-frame sample.
    assert r["sequence_frames"] == 60


def test_soak_window_must_fit(sample_dir):
    with pytest.raises(Exception, match="window 100 must be at least 1 and at most half"):
        bench_soak.soak(sample_dir, frames=150, window=100)


def test_process_sample_reads_proc():
    s = bench_soak.process_sample()
    assert s["rss_mib"] > 1 and 0 < s["anon_mib"] <= s["rss_mib"] and s["fds"] >= 3 and s["threads"] >= 1
