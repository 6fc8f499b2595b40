"""SIGINT / SIGTERM during a long `synth` and `batch`: the exit status says interrupted (130) or
terminated (143), no partial output or temporary file is left, and what was written is whole."""

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.subprocess]

ROOT = Path(__file__).resolve().parents[2]
FIG12 = ROOT / "data" / "paper" / "fig12.dxf"
SLOW = {"restarts": 64, "outer_max": 3000, "alpha": 0.999, "schedule": "geometric", "stop_loops": 100000}
LONG = [a for key, value in SLOW.items() for a in ("--set", f"anneal.{key}={value!r}".replace("'", '"'))]


def default_sigint() -> None:
    """In the child: Ctrl-C as a terminal's foreground process has it. A runner started in the
    background of a non-interactive shell (``cmd &``) ignores SIGINT, and its children inherit
    that, so without this the SIGINT cases would test the runner, not the command."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def signalled(cmd, signum, wait: float) -> subprocess.CompletedProcess:
    """Start ``cmd``, send ``signum`` after ``wait`` seconds, collect it."""
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, preexec_fn=default_sigint
    )
    time.sleep(wait)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


@pytest.mark.parametrize(
    "signum,status,word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")]
)
def test_synth_interrupted_leaves_nothing(tmp_path, signum, status, word):
    outs = [tmp_path / "c.dxf", tmp_path / "c.json"]
    cmd = [sys.executable, "-m", "splinesynth", "synth", str(FIG12), *[a for o in outs for a in ("-o", str(o))], *LONG]
    done = signalled(cmd, signum, 3.0)
    assert done.returncode == status, done.stderr
    assert f"splinesynth: {word}" in done.stderr and "Traceback" not in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no outputs, no .rrd, no .part files


def test_batch_terminated_keeps_whole_files_only(tmp_path):
    designs = tmp_path / "designs"
    designs.mkdir()
    for i in range(3):
        shutil.copy(FIG12, designs / f"d{i}.dxf")
        (designs / f"d{i}.toml").write_text(
            "[anneal]\n" + "".join(f"{key} = {value!r}\n".replace("'", '"') for key, value in SLOW.items())
        )
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "splinesynth",
        "batch",
        str(designs),
        "-o",
        str(out),
        "--jobs",
        "1",
        "--formats",
        "dxf,json,rrd",
    ]
    done = signalled(cmd, signal.SIGTERM, 5.0)
    assert done.returncode == 143, done.stderr
    assert not list(out.rglob("*.part"))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False
    for path in out.rglob("*.json"):  # every file left is whole
        json.loads(path.read_text())
    for path in out.rglob("*.rrd"):
        assert path.stat().st_size > 0
