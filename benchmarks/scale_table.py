"""The same curve in any unit (issue 14): a drawing scaled by s must give the curve scaled by s.

Each case is loaded as shipped (``data/paper/*.dxf`` with their sidecars, the drawings of
``data/designs`` but ``broken/``), then rebuilt through the Python API at s = 1, 25.4 and 1000:
every obstacle's outline and holes times s, re-split into convex pieces by ``Obstacle.from_polygon``
as a reader would (a solid's vertices and pieces times s), the initial control polygon times s, and
every length setting times s (tolerance, eps_max, through points and their tolerance; a curvature
bound over s). Each is synthesized with the case's own seed, and the control points over s are
compared with those of the rebuilt s = 1 problem (the rebuild itself is checked against the loaded
problem: same control points bit for bit, or the table says so).

Pass: max |P_s / s - P_1| <= 1e-4 x the chord, under ``[cost] scale = "chord"``. The paper cases
ship ``scale = "paper"`` (the paper's raw terms, not meant to be unit-free); they run under
"chord" for the check, and under "paper" too as the contrast (their rows say "not expected").

    .venv/bin/python benchmarks/scale_table.py [--cases fig09 duct_1] [--factors 25.4 1000]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import report  # noqa: E402

import splinesynth as ss  # noqa: E402

TOLERANCE = 1e-4  # control points equal to this share of the chord
FACTORS = (25.4, 1000.0)
PAPER = report.ROOT / "data" / "paper"
DESIGNS = report.ROOT / "data" / "designs"


def cases() -> dict[str, Path]:
    """The paper's planar cases and every design drawing or mesh (``broken/`` left out), by stem."""
    found = {p.stem: p for p in sorted(PAPER.glob("*.dxf"))}
    for p in sorted(DESIGNS.rglob("*")):
        if p.suffix.lower() in (".dxf", ".stl") and "broken" not in p.parts:
            found[p.stem] = p
    return found


def scaled_obstacle(o: ss.Obstacle, s: float) -> ss.Obstacle:
    """The obstacle times s: a planar one re-split into convex pieces from its scaled rings (as a
    reader would build it), a solid one with its vertices and pieces scaled."""
    if o.dim == 3:
        assert o.faces is not None
        return ss.Obstacle.from_mesh(o.outline * s, o.faces, [p * s for p in o.pieces], source=o.source, layer=o.layer)
    return ss.Obstacle.from_polygon(o.outline * s, [h * s for h in o.holes], source=o.source, layer=o.layer)


def scaled_settings(problem: ss.Problem, s: float, scale: str) -> dict[str, dict]:
    """The problem's resolved settings with every length times s and a curvature bound over s,
    under ``[cost] scale``. The tolerance is the resolved clearance (a tube's D/2 included), so the
    tube diameter is not passed again."""
    c, a, curve = problem.cost, problem.anneal, problem.initial_curve
    cost = {f.name: getattr(c, f.name) for f in dataclasses.fields(c)}
    cost.update(tolerance=float(c.tolerance) * s, scale=scale, min_bend_radius=None)
    cost.pop("tube_diameter", None)
    if c.curvature_max is not None:
        cost["curvature_max"] = float(c.curvature_max) / s
    anneal = {f.name: getattr(a, f.name) for f in dataclasses.fields(a)}
    anneal["eps_max"] = float(a.eps_max) * s
    curve_settings: dict = dict(
        order=curve.order,
        control_points=curve.n_control,
        knots=[float(k) for k in curve.knots],
        variable_knots=problem.variable_knots,
        knot_spacing=problem.knot_spacing,
    )
    for key, tangent in (("start_tangent", problem.start_tangent), ("end_tangent", problem.end_tangent)):
        if tangent is not None:
            curve_settings[key] = tuple(float(x) for x in tangent)
    through = getattr(problem, "through", None)
    if through is not None:
        curve_settings["through"] = tuple(tuple(float(x) * s for x in w) for w in through)
        curve_settings["through_tolerance"] = float(problem.through_tolerance) * s
    return {
        "curve": curve_settings,
        "cost": {k: v for k, v in cost.items() if v is not None},
        "anneal": anneal,
        "limits": {f.name: getattr(problem.limits, f.name) for f in dataclasses.fields(problem.limits)},
    }


def scaled_problem(problem: ss.Problem, s: float, scale: str) -> ss.Problem:
    """The problem rebuilt through ``make_problem`` with the drawing scaled by s."""
    return ss.make_problem(
        [scaled_obstacle(o, s) for o in problem.obstacles],
        problem.initial_curve.control_points * s,
        scaled_settings(problem, s, scale),
        where=f"{problem.source} x{s:g}",
    )


def control_points(problem: ss.Problem, seed: int) -> np.ndarray:
    result = ss.synthesize(problem, seed=seed)
    shape = getattr(result, "curve", None)
    assert shape is not None, "a curve problem"
    return np.asarray(shape.control_points)


def case_rows(name: str, path: Path, factors: tuple[float, ...], scale: str) -> list[dict]:
    """One row per factor: the largest control-point difference over the chord, and pass."""
    loaded = ss.load_problem(path)
    seed = loaded.anneal.seed
    base = scaled_problem(loaded, 1.0, scale)
    reference = control_points(base, seed)
    rebuilt_same = bool(np.array_equal(reference, control_points(loaded, seed))) if loaded.cost.scale == scale else None
    rows = []
    for s in factors:
        start = time.perf_counter()
        points = control_points(scaled_problem(loaded, s, scale), seed)
        same_count = points.shape == reference.shape  # escalation may add control points in one and not the other
        difference = float(np.max(np.abs(points / s - reference))) / base.chord if same_count else math.inf
        rows.append(
            dict(
                case=name,
                scale=scale,
                factor=s,
                difference=difference,
                passed=difference <= TOLERANCE,
                expected=scale == "chord",
                rebuild_identical=rebuilt_same,
                control_points=[len(reference), len(points)],
                seconds=time.perf_counter() - start,
            )
        )
    return rows


def json_safe(data):
    """``data`` with every infinite float as None (JSON has no infinity)."""
    if isinstance(data, dict):
        return {k: json_safe(v) for k, v in data.items()}
    if isinstance(data, list):
        return [json_safe(v) for v in data]
    return None if isinstance(data, float) and not math.isfinite(data) else data


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="*", help="case stems (default: all)")
    parser.add_argument("--factors", nargs="*", type=float, default=list(FACTORS))
    parser.add_argument("--print-only", action="store_true", help="leave results.json and README.md alone")
    args = parser.parse_args(argv)
    every = cases()
    chosen = {n: every[n] for n in args.cases} if args.cases else every
    started = time.perf_counter()
    rows: list[dict] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, path in chosen.items():
            scales = ["chord", "paper"] if ss.load_problem(path).cost.scale == "paper" else ["chord"]
            for scale in scales:
                rows.extend(case_rows(name, path, tuple(args.factors), scale))
                print(f"{name} ({scale}) done", file=sys.stderr, flush=True)
    seconds = time.perf_counter() - started
    checked = [r for r in rows if r["expected"]]
    lines = [
        f"{seconds:.0f} s. Control points of the drawing scaled by s, over s, against the "
        f"unscaled ones; pass: max difference <= {TOLERANCE:g} x the chord. Paper cases run under scale = "
        '"chord" (checked) and "paper" (their shipped setting: the raw terms, not expected to pass).',
        "",
        "| case | cost scale | s | max control-point difference / chord | pass |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        verdict = ("yes" if r["passed"] else "NO") if r["expected"] else ("yes" if r["passed"] else "no (not expected)")
        n1, ns = r["control_points"]
        difference = f"{r['difference']:.2e}" if n1 == ns else f"{n1} vs {ns} control points (escalation)"
        lines.append(f"| {r['case']} | {r['scale']} | {r['factor']:g} | {difference} | {verdict} |")
    lines += [
        "",
        f"scale = chord: {sum(r['passed'] for r in checked)}/{len(checked)} pass.",
    ]
    not_identical = sorted({r["case"] for r in rows if r["rebuild_identical"] is False})
    if not_identical:
        lines.append(
            f"Rebuilt through the API at s = 1, not bit-identical to the loaded problem: {', '.join(not_identical)}."
        )
    if args.print_only:
        print("\n".join(lines))
    else:
        data = dict(machine=report.machine(), seconds=seconds, tolerance=TOLERANCE, rows=rows)
        report.publish("scale", lines, json_safe(data))
    return 0 if all(r["passed"] for r in checked) else 1


if __name__ == "__main__":
    sys.exit(main())
