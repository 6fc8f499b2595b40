"""3D: what the solid-obstacle additions cost and deliver.

- fig15 (the paper's Figs. 15-16: a bicubic Bezier patch over a block, 4 interior control points
  free, 8 edge ones sliding): warm wall time per synthesis over several seeds (the paper: ~275 s
  on a SparcStation 1+; target <= 1 s), certified clearance, evaluations.
- A 3D route past a real nonconvex part of the shared corpus (data/routes/example012.toml): the
  CoACD decomposition with an empty cache and from the cache, then the synthesis.
- The convex-polytope distance kernel against trimesh's signed distance, per point.
- Cost evaluations per second for the fig15 surface and a 3D curve.

    .venv/bin/python benchmarks/solids.py
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import report  # noqa: E402
from scaling import evaluation_rate  # noqa: E402

import splinesynth as ss  # noqa: E402
from splinesynth.geometry.distance import signed_distances_3d  # noqa: E402
from splinesynth.geometry.obstacles import pack_obstacles  # noqa: E402
from splinesynth.pipeline.curve import kernel_inputs  # noqa: E402
from splinesynth.pipeline.surface import surface_kernel_inputs  # noqa: E402

FIG15 = report.ROOT / "data" / "paper" / "fig15.stl"
ROUTE = report.ROOT / "data" / "routes" / "example012.toml"
PART = report.ROOT.parent / "shared" / "corpus" / "stl" / "openscad_example012_ascii.stl"
SEEDS = (12345678, 29, 19483, 675391, 583, 9725, 462383)
TARGET_FIG15_S = 1.0


def fig15() -> dict:
    problem = ss.load_problem(FIG15)
    ss.synthesize(problem)  # compile / load the kernels
    runs = []
    for seed in SEEDS:
        start = time.perf_counter()
        result = ss.synthesize(problem, seed=seed)
        runs.append((time.perf_counter() - start, result))
    seconds = [s for s, _ in runs]
    k = surface_kernel_inputs(problem)
    return dict(
        median_s=statistics.median(seconds),
        max_s=max(seconds),
        feasible=sum(r.feasible for _, r in runs),
        runs=len(runs),
        clearance_min=min(r.clearance for _, r in runs),
        tolerance=problem.cost.tolerance,
        cost_median=statistics.median(r.cost["total"] for _, r in runs),
        evaluations_median=statistics.median(r.evaluations for _, r in runs),
        rate=evaluation_rate(k.control_points.copy(), k),
    )


def route() -> dict:
    import os

    with tempfile.TemporaryDirectory() as cache:
        os.environ["SPLINESYNTH_CACHE"] = cache
        start = time.perf_counter()
        ss.load_problem(PART, config=ROUTE)
        cold = time.perf_counter() - start
        start = time.perf_counter()
        problem = ss.load_problem(PART, config=ROUTE)
        warm = time.perf_counter() - start
    ss.synthesize(problem)
    start = time.perf_counter()
    result = ss.synthesize(problem)
    k = kernel_inputs(problem)
    return dict(
        load_cold_s=cold,
        load_cached_s=warm,
        pieces=sum(len(o.pieces) for o in problem.obstacles),
        synth_s=time.perf_counter() - start,
        clearance=result.clearance,
        tolerance=problem.cost.tolerance,
        feasible=result.feasible,
        evaluations=result.evaluations,
        rate=evaluation_rate(problem.initial_curve.control_points.copy(), k),
    )


def distance_kernel() -> dict:
    import trimesh

    sphere = trimesh.load(report.ROOT.parent / "shared" / "corpus" / "stl" / "trimesh_unit_sphere.stl")
    rng = np.random.default_rng(1)
    out = {}
    for name, mesh in (("box (12 triangles)", trimesh.creation.box()), ("icosphere (1280 triangles)", sphere)):
        packed = pack_obstacles([ss.Obstacle.from_mesh(mesh.vertices, mesh.faces, [mesh.vertices])], 0.0)
        points = rng.uniform(-2, 2, size=(20_000, 3))
        signed_distances_3d(points[:10], packed.vertices, packed.normals, packed.piece_start)
        start = time.perf_counter()
        ours = signed_distances_3d(points, packed.vertices, packed.normals, packed.piece_start)[:, 0]
        ours_us = (time.perf_counter() - start) / len(points) * 1e6
        start = time.perf_counter()
        theirs = -trimesh.proximity.signed_distance(mesh, points[:2000])
        theirs_us = (time.perf_counter() - start) / 2000 * 1e6
        out[name] = dict(
            ours_us=ours_us, trimesh_us=theirs_us, max_difference=float(np.abs(ours[:2000] - theirs).max())
        )
    return out


def main() -> int:
    f, r, d = fig15(), route(), distance_kernel()
    lines = [
        "| case | result |",
        "|---|---|",
        f"| fig15 surface, warm, {f['runs']} seeds | median {f['median_s']:.2f} s, max {f['max_s']:.2f} s "
        f"(target <= {TARGET_FIG15_S:g} s: {'met' if f['max_s'] <= TARGET_FIG15_S else 'MISSED'}; the paper ~275 s); "
        f"feasible {f['feasible']}/{f['runs']}, certified clearance >= {f['clearance_min']:.4g} (t = {f['tolerance']:g}); "
        f"median cost {f['cost_median']:.4g}, {f['evaluations_median']:.0f} evaluations |",
        f"| fig15 surface cost kernel (13 x 13 samples) | {f['rate']:.3g} evaluations/s |",
        f"| route past openscad example012 (nonconvex, 64 triangles) | CoACD {r['pieces']} pieces: "
        f"{r['load_cold_s']:.2f} s with an empty cache, {r['load_cached_s'] * 1e3:.0f} ms cached; synthesis "
        f"{r['synth_s'] * 1e3:.0f} ms, certified clearance {r['clearance']:.4g} (t = {r['tolerance']:g}, "
        f"{'feasible' if r['feasible'] else 'INFEASIBLE'}), {r['evaluations']} evaluations |",
        f"| 3D curve cost kernel (that route) | {r['rate']:.3g} evaluations/s |",
    ]
    for name, v in d.items():
        lines.append(
            f"| polytope distance, {name} | {v['ours_us']:.2f} us/point (trimesh {v['trimesh_us']:.1f} us/point; "
            f"largest difference {v['max_difference']:.1e}) |"
        )
    report.publish("solids", lines, dict(fig15=f, route=r, distance=d))
    return 0


if __name__ == "__main__":
    sys.exit(main())
