"""Boundaries: `batch` never reads designs from outside DIR through symlinks and never writes
outside OUTDIR; settings are data, never executed; the viewer binds where it is told (127.0.0.1)."""

import json
import os
import shutil
from pathlib import Path

import pytest

from splinesynth.cli.main import main
from splinesynth.cli.view import DEFAULT_BIND, viewer_args

pytestmark = [pytest.mark.slow, pytest.mark.subprocess]

ROOT = Path(__file__).resolve().parents[2]
FIG05 = ROOT / "data" / "paper" / "fig05.dxf"


def test_symlinks_out_of_dir_are_not_followed_and_nothing_is_written_outside_outdir(tmp_path, capsys):
    outside = tmp_path / "outside"
    outside.mkdir()
    shutil.copy(FIG05, outside / "secret.dxf")
    designs = tmp_path / "designs"
    (designs / "sub").mkdir(parents=True)
    (designs / "splinesynth.toml").write_text("[anneal]\nrestarts = 1\nouter_max = 5\n")
    shutil.copy(FIG05, designs / "sub" / "a.dxf")
    shutil.copy(FIG05, designs / "b.dxf")
    (designs / "linked.dxf").symlink_to(outside / "secret.dxf")  # a file symlink leading out
    (designs / "linkdir").symlink_to(outside, target_is_directory=True)  # a folder symlink leading out
    out = tmp_path / "out"
    out.mkdir()
    escape = tmp_path / "escape"
    escape.mkdir()
    (out / "sub").symlink_to(escape, target_is_directory=True)  # OUTDIR/sub leads out
    before = sorted(p.name for p in outside.iterdir())
    assert main(["batch", str(designs), "-o", str(out), "--jobs", "1", "--formats", "json"]) == 0
    rows = {r["path"]: r for r in json.loads((out / "summary.json").read_text())["designs"]}
    assert set(rows) == {"b.dxf", "sub/a.dxf"}  # neither symlink was read
    assert rows["b.dxf"]["status"] == "ok" and (out / "b.json").is_file()
    assert rows["sub/a.dxf"]["status"] == "failed"
    assert "refusing to write outside OUTDIR" in rows["sub/a.dxf"]["error"]
    assert list(escape.iterdir()) == [] and sorted(p.name for p in outside.iterdir()) == before


def test_batch_outputs_stay_under_outdir(tmp_path, capsys):
    designs = tmp_path / "d"
    (designs / "x" / "y").mkdir(parents=True)
    (designs / "splinesynth.toml").write_text("[anneal]\nrestarts = 1\nouter_max = 5\n")
    shutil.copy(FIG05, designs / "x" / "y" / "odd..name.dxf")
    out = tmp_path / "o"
    assert main(["batch", str(designs), "-o", str(out), "--jobs", "1", "--formats", "json"]) == 0
    written = [p for p in tmp_path.rglob("*") if p.is_file() and not p.is_relative_to(designs)]
    assert written and all(p.resolve().is_relative_to(out.resolve()) for p in written)


def test_settings_are_data_never_executed(tmp_path, capsys):
    marker = tmp_path / "pwned"
    source = tmp_path / "part.dxf"
    shutil.copy(FIG05, source)
    source.with_suffix(".toml").write_text(f"[anneal]\nseed = \"__import__('os').system('touch {marker}')\"\n")
    assert main(["synth", str(source), "-o", str(tmp_path / "c.dxf"), "--no-rrd"]) == 2
    assert "[anneal] seed must be an integer" in capsys.readouterr().err
    assert (
        main(
            [
                "synth",
                str(FIG05),
                "-o",
                str(tmp_path / "c.dxf"),
                "--no-rrd",
                "--set",
                f"cost.inside=__import__('os').system('touch {marker}')",
            ]
        )
        == 2
    )
    assert not marker.exists() and not (tmp_path / "c.dxf").exists()


def test_viewer_binds_to_loopback_unless_told_otherwise():
    args = viewer_args("x.rrd")
    assert DEFAULT_BIND == "127.0.0.1" and args[args.index("--bind") + 1] == "127.0.0.1"
    other = viewer_args("x.rrd", bind="10.0.0.7")
    assert other[other.index("--bind") + 1] == "10.0.0.7"


def test_pool_workers_share_the_cores_between_their_restart_threads(monkeypatch):
    """Each local worker runs a design's restarts on cores // jobs threads (no oversubscription)."""
    import queue
    import signal

    from splinesynth.batch import pool as batch_pool

    monkeypatch.setattr(batch_pool, "warm_up", lambda formats: None)
    monkeypatch.setenv("SPLINESYNTH_THREADS", "")
    previous = signal.getsignal(signal.SIGINT)
    try:
        events = queue.SimpleQueue()
        batch_pool._init_worker(events, (), 1)
        assert os.environ["SPLINESYNTH_THREADS"] == "1"
        assert events.get()[0] == "ready"
    finally:
        signal.signal(signal.SIGINT, previous)
