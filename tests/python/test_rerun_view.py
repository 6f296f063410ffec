"""--rerun-save writes a recording that the Rerun SDK reads back with the entities of the view."""
from __future__ import annotations

import os

import pytest

rr = pytest.importorskip("rerun")

from linktrack import cli, synth  # noqa: E402
import linktrack  # noqa: E402


def _entity_paths(rrd: str) -> set:
    """The entity paths of an .rrd, through whichever reader the installed SDK offers."""
    try:
        from rerun.chunk import RrdReader
        return set(RrdReader(rrd).store().schema().entity_paths())
    except ImportError:
        import rerun.dataframe as rdf  # older SDKs
        rec = rdf.load_recording(rrd)
        return {c.entity_path for c in rec.schema().component_columns()}


@pytest.fixture(scope="module")
def seq(tmp_path_factory) -> str:
    out = str(tmp_path_factory.mktemp("rerun") / "seq")
    synth.generate(out, frames=3, width=160, height=120, seed=3, progress=False)
    return out


def test_track_rerun_save_holds_image_contours_edges_meshes_truth_and_series(seq, tmp_path, capsys):
    rrd = str(tmp_path / "run.rrd")
    assert cli.main(["track", seq, "--rerun-save", rrd, "--quiet"]) == 0, capsys.readouterr().err
    assert os.path.getsize(rrd) > 0
    paths = _entity_paths(rrd)
    names = linktrack.Sequence.open(seq).arm.link_names
    expected = {"/world/camera", "/world/camera/image", "/edges", "/timings/total", "/timings/edges"}
    for n in names:
        expected |= {f"/world/estimate/{n}", f"/world/truth/{n}", f"/world/camera/image/contours/{n}",
                     f"/scores/{n}", f"/inliers/{n}"}
    assert expected <= paths, sorted(expected - paths)
    try:
        from rerun.chunk import RrdReader
    except ImportError:
        return
    # What each entity holds, and that the per-frame ones are on the frame timeline.
    lines = RrdReader(rrd).store().summary().splitlines()

    def cols(entity):
        return " ".join(l for l in lines if l.split(" ")[0] == entity)

    assert "Pinhole:image_from_camera" in cols("/world/camera") and "Transform3D" in cols("/world/camera")
    assert "Mesh3D:vertex_positions" in cols(f"/world/estimate/{names[0]}")
    assert "Transform3D" in cols(f"/world/truth/{names[0]}")
    for e in ("/world/camera/image", f"/scores/{names[0]}", "/timings/total", "/edges"):
        assert "'frame'" in cols(e), e


def test_eval_rerun_save_shows_estimate_and_truth(seq, tmp_path, capsys):
    out = str(tmp_path / "out")
    linktrack.track_sequence(seq, out_dir=out)
    rrd = str(tmp_path / "eval.rrd")
    assert cli.main(["eval", seq, out, "--rerun-save", rrd]) == 0, capsys.readouterr().err
    paths = _entity_paths(rrd)
    n = linktrack.Sequence.open(seq).arm.link_names[0]
    assert {f"/world/estimate/{n}", f"/world/truth/{n}", f"/translation_error_mm/{n}", "/world/camera/image"} <= paths
