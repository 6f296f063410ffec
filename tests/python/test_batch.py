"""track-many and bench accuracy on Ray: the same figures as in one process; failures and bad addresses."""
from __future__ import annotations

import os
import socket

import pytest

from linktrack import batch, bench, cli, synth

FIGURES = ("frames", "bad_frames", "success", "t_median_mm", "out_of_view_add_mm")


@pytest.fixture(scope="module")
def seqs(tmp_path_factory) -> list:
    root = tmp_path_factory.mktemp("batch")
    out = []
    for i, scenario in enumerate(("basic", "occluder", "leaving")):
        p = str(root / f"s{i}")
        synth.generate(p, frames=3, width=160, height=120, seed=20 + i, scenario=scenario, progress=False)
        out.append(p)
    return out


def _broken(tmp_path) -> str:
    p = tmp_path / "broken"
    p.mkdir()
    (p / "sequence.json").write_text("{not json")
    return str(p)


def test_track_many_without_ray_reports_a_failed_sequence_and_finishes_the_rest(seqs, tmp_path):
    rows = batch.track_many(seqs[:2] + [_broken(tmp_path)], str(tmp_path / "out"), as_rows=True)
    assert [r["error"] is None for r in rows] == [True, True, False]
    assert "broken" in rows[2]["error"] or "sequence.json" in rows[2]["error"]
    assert rows[0]["frames"] == 3 and rows[0]["success"] is not None
    assert os.path.isfile(tmp_path / "out" / "s0" / "status.csv")


def test_track_many_returns_a_table(seqs, tmp_path):
    pd = pytest.importorskip("pandas")
    t = batch.track_many(seqs[:1], str(tmp_path / "out"), configs=[None, '{"refine": {"skip_consistent": false}}'])
    assert isinstance(t, pd.DataFrame) and len(t) == 2
    assert list(t["config"]) == ["defaults", "config1"]
    assert os.path.isfile(tmp_path / "out" / "s0" / "config1" / "config.json")


def test_ray_gives_the_same_figures_as_one_process(seqs, tmp_path, capsys):
    pytest.importorskip("ray")
    items = seqs + [_broken(tmp_path)]
    plain = batch.track_many(items, str(tmp_path / "plain"), as_rows=True)
    rc = cli.main(["track-many", *items, "--out", str(tmp_path / "ray"), "--ray", "--quiet"])
    out = capsys.readouterr().out
    assert rc == 1  # one task failed
    assert "3 of 4 tasks done on Ray (local)" in out
    lines = open(tmp_path / "ray" / "summary.csv").read().splitlines()
    header = lines[0].split(",")
    on_ray = [dict(zip(header, l.split(","))) for l in lines[1:]]
    for p, r in zip(plain, on_ray):
        for k in FIGURES:
            assert ("" if p[k] is None else str(p[k])) == r[k], (p["sequence"], k)
        assert (p["error"] is None) == (r["error"] == "")
    # The poses written are the same too.
    for i in range(3):
        a = open(tmp_path / "plain" / f"s{i}" / "link0.txt").read()
        b = open(tmp_path / "ray" / f"s{i}" / "link0.txt").read()
        assert a == b


def test_bench_accuracy_on_ray_matches_one_process(tmp_path):
    pytest.importorskip("ray")
    cache = str(tmp_path / "cache")
    a = bench.bench_accuracy(2, 3, 40, cache=cache, width=160, height=120)
    b = bench.bench_accuracy(2, 3, 40, cache=cache, width=160, height=120, ray="local")
    for ra, rb in zip(a["rows"], b["rows"]):
        assert (ra["seed"], ra["success"], ra["t_median_mm"]) == (rb["seed"], rb["success"], rb["t_median_mm"])
    assert a["mean_success"] == b["mean_success"]


def test_an_address_that_does_not_answer_is_one_line(seqs, tmp_path, capsys):
    pytest.importorskip("ray")
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # a port nobody listens on
    rc = cli.main(["track-many", seqs[0], "--out", str(tmp_path / "o"), "--ray", f"127.0.0.1:{port}", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "does not answer" in err
    assert not os.path.exists(tmp_path / "o")


def test_a_missing_extra_names_it(monkeypatch, seqs, tmp_path, capsys):
    import sys
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails
    rc = cli.main(["track-many", seqs[0], "--out", str(tmp_path / "o"), "--ray", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "pip install 'linktrack[ray]'" in err
