"""docs/configuration.md is generated from the tracker's key table: every key of the configuration is
described there, and the committed page is what the generator writes today."""
import json
import pathlib
import subprocess
import sys

import linktrack
from linktrack import config_docs

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_every_key_of_the_configuration_is_described():
    assert config_docs.undocumented() == []
    table = [k["key"] for k in linktrack.tracker_config_keys()]
    assert sorted(table) == sorted(k for k, _ in config_docs.leaves(json.loads(linktrack.default_tracker_config())))
    assert len(set(table)) == len(table)
    for k in linktrack.tracker_config_keys():
        assert json.loads(k["default"]) is not None, k


def test_undocumented_finds_a_key_missing_from_the_table(monkeypatch):
    real = linktrack._core.tracker_config_keys
    monkeypatch.setattr(linktrack._core, "tracker_config_keys", lambda: [k for k in real() if k["key"] != "inlier_px"])
    assert config_docs.undocumented() == ["inlier_px"]


def test_committed_page_is_current():
    page = (ROOT / "docs" / "configuration.md").read_text()
    assert page == config_docs.markdown(), "docs/configuration.md is stale: run python tools/config_docs.py"
    for k in linktrack.tracker_config_keys():
        assert f"`{k['key']}`" in page


def test_check_mode_of_the_tool_fails_on_a_stale_page(tmp_path):
    tool = [sys.executable, str(ROOT / "tools" / "config_docs.py")]
    p = subprocess.run(tool + ["--check"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    stale = tmp_path / "configuration.md"
    stale.write_text(config_docs.markdown().replace("`reacquire.step_deg`", "`reacquire.step`"))
    p = subprocess.run(tool + ["--check", "--page", str(stale)], capture_output=True, text=True)
    assert p.returncode == 1 and "stale" in p.stderr
    p = subprocess.run(tool + ["--page", str(stale)], capture_output=True, text=True)
    assert p.returncode == 0 and stale.read_text() == config_docs.markdown()
