"""A missing optional package is a one-line message naming the extra, before anything is written."""
from __future__ import annotations

import os
import sys

import pytest

from linktrack import cli, synth
from linktrack.optional import MissingExtra, require


def test_require_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "rosbags", None)
    with pytest.raises(MissingExtra, match=r"pip install 'linktrack\[ros\]'"):
        require("rosbags", "ros", "reading a ROS bag")
    assert require("json", "ros", "x").dumps(1) == "1"


def test_the_command_line_says_which_extra_to_install(monkeypatch, tmp_path, capsys):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
    monkeypatch.setitem(sys.modules, "rerun", None)
    rc = cli.main(["track", str(bag), "--image-topic", "/i", "--camera-info-topic", "/c", "--world-frame", "w",
                   "--camera-frame", "c", "--arm", "a.json", "--initial-poses", "p.json", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "linktrack[ros]" in err, err
    seq = str(tmp_path / "seq")
    synth.generate(seq, frames=2, width=96, height=72, seed=1, progress=False)
    out = tmp_path / "out"
    rc = cli.main(["track", seq, "--rerun-save", str(tmp_path / "r.rrd"), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "linktrack[rerun]" in err, err
    assert not os.path.exists(out)
