"""The previews and run logs of a batch drawn by the client (``Task.deferred``, ``batch.task.finish``)
are the files, notes and errors a worker gives when it draws them itself: the same PNG bytes, a
run log with the same entities, the same row; a writer that fails fails the design the same way;
and the local pool with two workers or fewer leaves them to the client (its workers never import
the preview or rerun) and stores the same pictures."""

from __future__ import annotations

import dataclasses
import gc
import json
import subprocess
import sys
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from splinesynth.batch import task as batch_task
from splinesynth.batch.task import Task, finish, run_design
from splinesynth.errors import ExportError

ROOT = Path(__file__).resolve().parents[2]
DESIGN = ROOT / "data" / "designs" / "brackets" / "bracket_a.dxf"
SETTINGS = ROOT / "data" / "designs" / "brackets" / "splinesynth.toml"
FORMATS = ("dxf", "json", "png", "rrd")
TIMING = ("seconds", "wall_seconds")


@pytest.fixture(autouse=True)
def earlier_garbage_collected():
    """Collect what earlier tests left in reference cycles (a writer's Popen warns as it goes), so
    that no warning of theirs lands in the notes of a design run here."""
    gc.collect()


def bracket_task(deferred: tuple[str, ...] = ()) -> Task:
    return Task(
        0,
        "brackets/bracket_a.dxf",
        str(DESIGN),
        DESIGN.read_bytes(),
        str(SETTINGS),
        SETTINGS.read_bytes(),
        FORMATS,
        "hash",
        "settings-hash",
        deferred=deferred,
    )


def without_timing(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in TIMING}


def entities(rrd: bytes, tmp_path: Path) -> set[str]:
    path = tmp_path / "log.rrd"
    path.write_bytes(rrd)
    return {str(c.entity_path) for c in RrdReader(path).stream().to_chunks()}


@pytest.mark.slow
def test_the_client_draws_what_the_worker_would(tmp_path):
    whole = run_design(bracket_task())
    deferred = bracket_task(("png", "rrd"))
    half = run_design(deferred)
    assert sorted(half.files) == ["dxf", "json"] and half.result is not None
    done = finish(deferred, half)
    assert list(done.files) == list(FORMATS) and done.result is None  # the formats' order, the result gone
    assert done.files["png"] == whole.files["png"]
    assert done.files["dxf"] is half.files["dxf"] and done.files["json"] is half.files["json"]  # the worker's
    assert entities(done.files["rrd"], tmp_path) == entities(whole.files["rrd"], tmp_path)
    assert without_timing(done.row) == without_timing(whole.row)
    assert done.row["wall_seconds"] > half.row["wall_seconds"]  # the drawing's time is the design's too


@pytest.mark.slow
def test_a_failing_writer_fails_the_design_as_in_the_worker(monkeypatch):
    from splinesynth.io import preview

    def refuse(result):
        raise ExportError("no room for a picture")  # the batch names the file

    monkeypatch.setattr(preview, "preview_png", refuse)
    in_worker = run_design(bracket_task())
    deferred = bracket_task(("png", "rrd"))
    in_client = finish(deferred, run_design(deferred))
    assert in_worker.row["status"] == in_client.row["status"] == "failed"
    assert in_client.row["error"] == in_worker.row["error"] == "bracket_a.png: no room for a picture"
    assert in_client.files == in_worker.files == {}
    assert without_timing(in_client.row) == without_timing(in_worker.row)


def test_a_failed_design_passes_through():
    failed = batch_task.failed(bracket_task(("png",)), "broken")
    assert finish(bracket_task(("png",)), failed) is failed


@pytest.mark.slow
@pytest.mark.subprocess
def test_the_local_pool_leaves_the_drawing_to_the_client_up_to_two_workers(tmp_path):
    """Through the command: with --jobs 1 the stored PNG is the one a worker draws, and no worker
    process of the run had the preview or rerun loaded (each reports its modules on its last task)."""
    tree = tmp_path / "tree" / "brackets"
    tree.mkdir(parents=True)
    (tree / "bracket_a.dxf").write_bytes(DESIGN.read_bytes())
    (tree / "splinesynth.toml").write_bytes(SETTINGS.read_bytes())
    code = (
        "import json, sys\n"
        "from splinesynth.batch import task\n"
        "real = task.run_design\n"
        "def spy(t):\n"
        "    outcome = real(t)\n"
        "    outcome.row['notes'] = json.dumps(sorted(m for m in ('splinesynth.io.preview', 'rerun') if m in sys.modules))\n"
        "    return outcome\n"
        "task.run_design = spy\n"
        "from splinesynth.batch import pool\n"
        "pool.run_design = spy\n"
        "from splinesynth.cli.main import main\n"
        "if __name__ == '__main__':\n"
        f"    sys.exit(main(['batch', {str(tmp_path / 'tree')!r}, '-o', {str(tmp_path / 'out')!r}, '--jobs', '1']))\n"
    )
    script = tmp_path / "spy.py"
    script.write_text(code)
    subprocess.run([sys.executable, str(script)], check=True, capture_output=True, cwd=tmp_path)
    (row,) = json.loads((tmp_path / "out" / "summary.json").read_text())["designs"]
    assert row["status"] == "ok" and json.loads(row["notes"]) == []  # the worker drew nothing
    assert row["outputs"] == [f"brackets/bracket_a.{fmt}" for fmt in FORMATS]
    whole = run_design(dataclasses.replace(bracket_task(), path="brackets/bracket_a.dxf"))
    assert (tmp_path / "out" / "brackets" / "bracket_a.png").read_bytes() == whole.files["png"]


@pytest.mark.subprocess
def test_a_worker_ends_without_the_interpreters_teardown(tmp_path):
    """``_exit_at_once`` (registered by every local worker): what was printed is flushed, the exit
    status is 0, and nothing of the teardown runs (an object's finalizer at module teardown)."""
    code = (
        "import atexit\n"
        "from splinesynth.batch.pool import _exit_at_once\n"
        "class Noisy:\n"
        "    def __del__(self):\n"
        "        print(' and the teardown ran', end='')\n"
        "kept = Noisy()\n"
        "atexit.register(_exit_at_once)\n"
        "print('all sent', end='')\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert (run.returncode, run.stdout) == (0, "all sent")


@pytest.mark.subprocess
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt: Linux only")
def test_a_worker_that_draws_previews_keeps_freed_memory():
    """A local worker given the png format (more workers than the client draws for) keeps freed
    memory as the client does: a picture-sized buffer made and freed again and again comes back
    without page faults; a worker without png leaves malloc as it is (the faults are there)."""
    code = (
        "import resource, sys\n"
        "import numpy as np\n"
        "from splinesynth.batch import pool\n"
        "pool.warm_up = lambda formats: None\n"
        "class Events:\n"
        "    def put(self, event): pass\n"
        "pool._init_worker(Events(), tuple(sys.argv[1].split(',')), 1)\n"
        "def faults():\n"
        "    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt\n"
        "    for _ in range(20):\n"
        "        picture = np.ones((900, 1200, 3), np.uint8)\n"
        "        copy = picture.copy()\n"
        "        del picture, copy\n"
        "    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before\n"
        "faults()\n"
        "print(faults())\n"
    )

    def faults(formats: str) -> int:
        run = subprocess.run(
            [sys.executable, "-c", code, formats], capture_output=True, text=True, cwd=ROOT, timeout=120
        )
        assert run.returncode == 0, run.stderr
        return int(run.stdout)

    assert faults("dxf,json,png,rrd") < 100
    assert faults("dxf,json") > 5000  # 20 rounds of two 3.2 MB buffers: ~790 pages each
