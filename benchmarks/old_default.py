"""The shipped default of an older commit on the route scenes, measured in the same run as today's:
issue 14's time target is "<= 2x today's default wall time per synthesis", where today's default is
the one before the issue's work (commit 73d1328, the parent of "Route classes: visibility graph...").

The old tree is ``git archive COMMIT splinesynth data/paper`` extracted once into
``out/old_default/<full sha>/`` (git's state is untouched; the folder is ignored by git and keeps
the old kernels' numba cache in its own ``__pycache__``, so only the first run compiles, ~1 min).
A worker process (``route_scenes_old.py``, this venv's python, ``PYTHONPATH`` = the old tree) builds
each scene with the old API and times its ``synthesize`` per seed. Its final curves are judged as
today's are: cost = today's cost function of the scene's problem in today's frame (``SceneCheck``
of ``peers_routes.py``: the old code annealed in raw drawing units, a different objective on the
synthetic scenes), valid = today's certified clearance >= the tolerance.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from io import BytesIO
from pathlib import Path

import numpy as np
from peers_routes import SceneCheck

import splinesynth as ss

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "out" / "old_default"
WORKER = Path(__file__).resolve().parent / "route_scenes_old.py"
DEFAULT_COMMIT = "73d1328"
TREE_PARTS = ("splinesynth", "data/paper")  # what the worker needs of the old tree
COMPLETE = ".complete"  # written last: a folder without it is a half-done extraction


def git(*args: str) -> bytes:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, check=True).stdout


def old_tree(commit: str) -> Path:
    """The old commit's splinesynth and paper cases, extracted once (atomically) into the cache;
    ValueError when ``commit`` names no commit."""
    try:
        sha = git("rev-parse", "--verify", "--quiet", f"{commit}^{{commit}}").decode().strip()
    except subprocess.CalledProcessError:
        raise ValueError(f"{commit!r} is not a commit of {ROOT}") from None
    tree = CACHE / sha
    if (tree / COMPLETE).is_file():
        return tree
    CACHE.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{sha[:7]}-", dir=CACHE))
    with tarfile.open(fileobj=BytesIO(git("archive", "--format=tar", sha, *TREE_PARTS))) as archive:
        archive.extractall(staging, filter="data")
    (staging / COMPLETE).write_text(f"git archive {sha} {' '.join(TREE_PARTS)}\n")
    try:
        os.rename(staging, tree)
    except OSError:  # another run extracted it meanwhile (or a stale half-done folder is in the way)
        if not (tree / COMPLETE).is_file():
            shutil.rmtree(tree, ignore_errors=True)
            os.rename(staging, tree)
        else:
            shutil.rmtree(staging, ignore_errors=True)
    return tree


class OldDefault:
    """A worker running the old commit's default synthesis, scene by scene, and today's judgement
    of its curves."""

    def __init__(self, commit: str = DEFAULT_COMMIT) -> None:
        self.commit = commit
        self.tree = old_tree(commit)
        env = {**os.environ, "PYTHONPATH": str(self.tree)}
        self.worker = subprocess.Popen(
            [sys.executable, str(WORKER), str(self.tree)],
            cwd=self.tree,
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )

    def close(self) -> None:
        if self.worker.stdin:
            self.worker.stdin.close()
        self.worker.wait(timeout=60)

    def request(self, scene: str, seeds: list[int]) -> dict:
        """The worker's reply for one scene (raw: the old code's own numbers)."""
        assert self.worker.stdin and self.worker.stdout
        self.worker.stdin.write(json.dumps({"scene": scene, "seeds": seeds}) + "\n")
        self.worker.stdin.flush()
        line = self.worker.stdout.readline()
        if not line:
            return {"scene": scene, "error": f"the worker ended (exit {self.worker.poll()}); see its stderr"}
        return json.loads(line)

    def run(self, scene: str, problem: ss.Problem, seeds: list[int]) -> tuple[list[dict], dict]:
        """One row per seed as ``route_quality.run_method`` gives (cost and validity by today's
        measures, seconds), and the reply's facts (warm-up time, the old code's own costs; or the
        error when the old code could not run the scene: then no rows)."""
        reply = self.request(scene, seeds)
        if "error" in reply:
            return [], {"error": reply["error"]}
        check = SceneCheck(problem)
        curve = problem.initial_curve
        if reply["order"] != curve.order or not np.array_equal(reply["knots"], curve.knots):
            return [], {"error": "the old code's curve has other knots or order than today's problem"}
        if reply["tolerance"] != check.tolerance:
            return [], {"error": f"the old code's tolerance {reply['tolerance']} is not {check.tolerance}"}
        rows = []
        for run in reply["runs"]:
            points = np.array(run["control_points"], dtype=float)
            clearance = check.clearance(points)
            rows.append(
                dict(
                    cost=float(check.common_cost(check.frame.inward(points))),
                    valid=bool(clearance >= check.tolerance),
                    seconds=run["seconds"],
                    clearance=clearance,
                    old_cost=run["cost"],
                    old_valid=run["feasible"],
                )
            )
        facts = dict(warmup_seconds=reply["warmup_seconds"], restarts=reply["restarts"])
        return rows, facts
