"""``[cost] tube_diameter`` on a surface problem (issue 17, point 4) is refused when the problem is
loaded: one line naming the settings file, exit status 2, nothing written; it was silently ignored."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

import splinesynth as ss
from splinesynth.cli.main import main
from splinesynth.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
FIG15 = ROOT / "data" / "paper" / "fig15.stl"  # its sidecar fig15.toml has [surface]


@pytest.mark.parametrize("flag", [["--tube-diameter", "1"], ["--set", "cost.tube_diameter=1"]])
def test_the_cli_refuses_a_surface_with_a_tube_diameter(tmp_path, capsys, flag):
    status = main(["synth", str(FIG15), *flag, "--no-rrd", "-o", str(tmp_path / "patch.stl")])
    err = capsys.readouterr().err.strip()
    assert status == 2 and list(tmp_path.iterdir()) == []
    assert len(err.splitlines()) == 1
    assert err.startswith(f"splinesynth: error: {FIG15.with_suffix('.toml')}: [cost] tube_diameter applies to curves")
    assert "this is a surface problem" in err


def test_the_json_error_names_the_settings_file(tmp_path, capsys):
    status = main(["synth", str(FIG15), "--tube-diameter", "1", "--no-rrd", "--json", "-o", str(tmp_path / "p.step")])
    record = json.loads(capsys.readouterr().out)
    assert status == 2 and record["exit_status"] == 2
    assert record["error"].startswith(f"{FIG15.with_suffix('.toml')}: [cost] tube_diameter applies to curves")


def test_load_problem_refuses_it_from_a_sidecar_too(tmp_path):
    shutil.copy(FIG15, tmp_path / "patch.stl")
    sidecar = tmp_path / "patch.toml"
    sidecar.write_text(FIG15.with_suffix(".toml").read_text().replace("[cost]\n", "[cost]\ntube_diameter = 2\n", 1))
    with pytest.raises(InputError, match=f"^{sidecar}: \\[cost\\] tube_diameter applies to curves"):
        ss.load_problem(tmp_path / "patch.stl")
    assert ss.load_problem(FIG15).cost.tube_diameter is None  # without it the patch loads as before
