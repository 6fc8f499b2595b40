"""A batch over meshes: a surface design (fig15) and a 3D route run like drawings; the surface's
area lands in its own column of the summary."""

import json
import shutil
from pathlib import Path

import pytest

from splinesynth.cli.main import main

pytestmark = [pytest.mark.slow, pytest.mark.subprocess]

ROOT = Path(__file__).resolve().parents[2]


def test_batch_runs_a_surface_and_a_spatial_curve(tmp_path, monkeypatch):
    monkeypatch.setenv("SPLINESYNTH_CACHE", str(tmp_path / "cache"))
    designs = tmp_path / "designs"
    designs.mkdir()
    for name in ("fig15.stl", "fig15.toml"):
        shutil.copy(ROOT / "data" / "paper" / name, designs / name)
    for name in ("cover.stl", "cover.toml"):
        shutil.copy(ROOT / "data" / "designs" / "solids" / name, designs / name)
    out = tmp_path / "out"
    assert main(["batch", str(designs), "-o", str(out), "--jobs", "1", "--formats", "json,png"]) == 0
    rows = {row["path"]: row for row in json.loads((out / "summary.json").read_text())["designs"]}
    patch, route = rows["fig15.stl"], rows["cover.stl"]
    assert patch["status"] == "ok", patch
    assert patch["area"] > 0 and patch["length"] is None and patch["clearance"] >= 0.5
    assert route["status"] == "ok", route
    assert route["length"] > 0 and route["area"] is None
    assert json.loads((out / "fig15.json").read_text())["items"][0]["entity"] == "B_SPLINE_SURFACE_WITH_KNOTS"
    assert "area" in (out / "summary.csv").read_text().splitlines()[0].split(",")
    assert (out / "index.html").read_text().count("<tr class=") == 2


def test_batch_applies_the_import_options_to_every_design(tmp_path):
    designs = tmp_path / "designs"
    designs.mkdir()
    for name in ("fig05.dxf", "fig05.toml"):
        shutil.copy(ROOT / "data" / "paper" / name, designs / name)
    runs = {}
    for units in ("mm", "cm"):
        out = tmp_path / units
        assert main(["batch", str(designs), "-o", str(out), "--jobs", "1", "--formats", "json", "--units", units]) == 0
        record = json.loads((out / "fig05.json").read_text())["splinesynth"]
        runs[units] = (record["units"], json.loads((out / "summary.json").read_text())["designs"][0])
    assert runs["mm"][0] != runs["cm"][0]  # the drawing was converted, so the design changed
    assert runs["mm"][1]["settings_hash"] != runs["cm"][1]["settings_hash"]  # --resume reruns it
