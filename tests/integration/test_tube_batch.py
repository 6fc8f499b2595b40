"""``batch --formats ...,stl`` (issue 17, point 4): a design whose settings set ``[cost] tube_diameter``
gets its tube (a watertight mesh, read back with trimesh), one without gets a failed row that says
why in one line (before its synthesis), a batch where no design can have a tube is refused before
any design runs (exit 2), and so is an unknown format."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import trimesh

from splinesynth.batch.discovery import discover
from splinesynth.batch.run import may_have_a_tube, refuse_tubeless
from splinesynth.cli.main import main
from splinesynth.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
FIG05 = ROOT / "data" / "paper" / "fig05.dxf"
FIG15 = ROOT / "data" / "paper" / "fig15.stl"
QUICK = "[anneal]\nrestarts = 1\nouter_max = 5\nroutes = 0\n"


def designs(folder: Path, **sidecars: str) -> Path:
    """A folder of fig05 copies named after ``sidecars``, each with that sidecar text ("" for none)."""
    folder.mkdir()
    for name, text in sidecars.items():
        shutil.copy(FIG05, folder / f"{name}.dxf")
        if text:
            (folder / f"{name}.toml").write_text(text)
    return folder


@pytest.mark.slow
@pytest.mark.subprocess
def test_a_design_with_a_diameter_gets_its_tube_and_one_without_a_row_that_says_why(tmp_path, capsys):
    folder = designs(tmp_path / "in", plain=QUICK, piped=QUICK + "[cost]\ntube_diameter = 0.2\n")
    out = tmp_path / "out"
    assert main(["batch", str(folder), "-o", str(out), "--jobs", "1", "--formats", "dxf,stl"]) == 0
    rows = {r["path"]: r for r in json.loads((out / "summary.json").read_text())["designs"]}
    piped, plain = rows["piped.dxf"], rows["plain.dxf"]
    assert piped["status"] in ("ok", "infeasible") and piped["outputs"] == ["piped.dxf", "piped.stl"]
    mesh = trimesh.load(out / "piped.stl", force="mesh", process=True)
    assert mesh.is_watertight and mesh.volume > 0
    assert plain["status"] == "failed" and plain["outputs"] == [] and not (out / "plain.dxf").exists()
    error = plain["error"]
    assert error.startswith(f"{folder / 'plain.dxf'}: no tube_diameter: --formats stl ")
    assert "\n" not in error and "Error" not in error and "splinesynth-batch-" not in error
    assert plain["evaluations"] is None  # refused before its synthesis
    assert "plain.dxf failed" in capsys.readouterr().err


def test_a_batch_where_no_design_can_have_a_tube_is_refused_before_any_run(tmp_path, capsys):
    folder = designs(tmp_path / "in", a="", b=QUICK)
    out = tmp_path / "out"
    assert main(["batch", str(folder), "-o", str(out), "--formats", "dxf,obj"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "tube_diameter" in err and "--formats dxf,obj" in err
    assert not out.exists()


def test_an_unknown_format_is_refused_in_one_line(tmp_path, capsys):
    folder = designs(tmp_path / "in", a=QUICK)
    assert main(["batch", str(folder), "-o", str(tmp_path / "out"), "--formats", "dxf,stlx"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "unknown format stlx" in err and "stl" in err


def test_which_designs_may_have_a_tube(tmp_path):
    folder = designs(tmp_path / "in", plain="", quick=QUICK, piped="[cost]\ntube_diameter = '6mm'\n", broken="[cost")
    shutil.copy(FIG15, folder / "patch.stl")
    shutil.copy(FIG15.with_suffix(".toml"), folder / "patch.toml")  # [surface]: an stl is its tessellation
    found = {d.path: may_have_a_tube(d) for d in discover(folder)}
    assert found == {"broken.dxf": False, "patch.stl": True, "piped.dxf": True, "plain.dxf": False, "quick.dxf": False}
    every = discover(folder)
    refuse_tubeless(every, ("dxf", "stl"), folder)  # one may: no refusal
    refuse_tubeless([d for d in every if not may_have_a_tube(d)], ("dxf", "json"), folder)  # no tube asked
    with pytest.raises(InputError, match="no design under"):
        refuse_tubeless([d for d in every if not may_have_a_tube(d)], ("dxf", "stl"), folder)
