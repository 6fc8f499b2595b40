"""The route scenes built with the API of an older splinesynth, and a worker that times that code's
default synthesis on them: the "old default" row of ``route_quality.py`` (issue 14's "today's
default", commit 73d1328, before route classes).

Run by ``old_default.py`` as ``python route_scenes_old.py OLD_TREE`` with ``PYTHONPATH=OLD_TREE``,
so ``import splinesynth`` is the old code (checked). The scenes of ``route_scenes.SCENES`` need
nothing newer than ``Obstacle.from_polygon`` and ``make_problem`` with ``[curve] control_points``
and ``[cost] tolerance``, which 73d1328 has: the same geometry, ends and settings. The paper's
fig09 and fig12 come from the old tree's own ``data/paper`` (the same DXF; its sidecar lacks only
``[cost] scale = "paper"``, which the old code does not know and whose raw terms it always used).

Protocol: one JSON request a line on stdin (``{"scene": name, "seeds": [1, 2, ...]}``), one JSON
reply a line on stdout: per seed the wall seconds of ``synthesize`` (perf_counter, after one
warm-up synthesis of the scene that loads or compiles the kernels), the final control points and
the old code's own cost, clearance and feasibility; or ``{"error": ...}`` when the old code cannot
build or run the scene.
"""

from __future__ import annotations

import json
import sys
import time
import traceback
import warnings
from pathlib import Path

import route_scenes

import splinesynth as ss


def problem(name: str, old_tree: Path) -> ss.Problem:
    """The scene's problem in the old API: the scene's own settings, or the old tree's paper case."""
    if name in route_scenes.PAPER:
        paper = ss.load_problem(old_tree / "data" / "paper" / f"{name}.dxf")
        assert isinstance(paper, ss.Problem)  # a curve problem: the paper cases have no [surface]
        return paper
    obstacles, path, settings = route_scenes.SCENES[name]()
    return ss.make_problem(obstacles, path, settings, where=name)


def run_scene(name: str, seeds: list[int], old_tree: Path) -> dict:
    """The old default on one scene: one warm-up synthesis, then one timed synthesis per seed."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p = problem(name, old_tree)
        start = time.perf_counter()
        ss.synthesize(p, seed=seeds[0])  # load (or, the first time, compile) the kernels: not timed
        warmup = time.perf_counter() - start
        runs = []
        for seed in seeds:
            start = time.perf_counter()
            r = ss.synthesize(p, seed=seed)
            seconds = time.perf_counter() - start
            assert isinstance(r, ss.Result)  # a curve problem's result
            runs.append(
                dict(
                    seed=seed,
                    seconds=seconds,
                    control_points=r.curve.control_points.tolist(),
                    cost=float(r.cost["total"]),
                    clearance=float(r.clearance),
                    feasible=bool(r.feasible),
                    evaluations=int(r.evaluations),
                )
            )
    curve = p.initial_curve
    return dict(
        scene=name,
        warmup_seconds=warmup,
        order=int(curve.order),
        knots=[float(x) for x in curve.knots],
        tolerance=float(p.cost.tolerance),
        restarts=int(p.anneal.restarts),
        runs=runs,
    )


def main() -> int:
    old_tree = Path(sys.argv[1]).resolve()
    reply_to = sys.stdout
    sys.stdout = sys.stderr  # anything the old code prints must not break the protocol
    if not Path(ss.__file__).resolve().is_relative_to(old_tree):
        reply_to.write(json.dumps({"error": f"splinesynth imported from {ss.__file__}, not {old_tree}"}) + "\n")
        return 2
    for line in sys.stdin:
        request = json.loads(line)
        try:
            reply = run_scene(request["scene"], list(request["seeds"]), old_tree)
        except Exception as error:  # the old code refusing a scene is a result to report, not a crash
            reply = dict(scene=request["scene"], error=f"{type(error).__name__}: {error}")
            traceback.print_exc()
        reply_to.write(json.dumps(reply) + "\n")
        reply_to.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
