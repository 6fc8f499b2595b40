"""What a run returns: plain dataclasses that every writer reads, so io/ never imports pipeline/."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from splinesynth.geometry.bspline import BSplineCurve
from splinesynth.geometry.corners import Corner
from splinesynth.geometry.waypoints import WaypointHit, missed

if TYPE_CHECKING:
    from typing_extensions import TypeIs

    from splinesynth.geometry.surface import BSplineSurface
    from splinesynth.model.problem import Problem

COST_TERMS = ("total", "obstacle", "length", "parametric", "curvature")


@dataclass(frozen=True)
class Trace:
    """One row per outer loop of the anneal, recorded by the kernel into preallocated arrays.

    temperature, step, acceptance : (L,) float -- T at the end of the loop, the step limit eps used,
        the share of proposals accepted in the loop.
    evaluations : (L,) int -- cumulative cost evaluations at the end of the loop.
    cost : (L, 5) float -- the current state's cost terms, columns in COST_TERMS order.
    best_cost : (L,) float -- the best total found so far.
    control_points, best_control_points : (L, n+1, dim) float -- current and best state.
    melt_temperature, melt_acceptance, melt_rounds -- the melting result (T0, acceptance at T0, rounds).
    stop_reason : why the loop ended ("unchanged", "outer_max", "final_temperature").
    knots, best_knots : (L, n+k+1) float -- the current and best knots (they change with
        ``[curve] variable_knots``; None in hand-built traces: the result's knots throughout).
    """

    temperature: np.ndarray
    step: np.ndarray
    acceptance: np.ndarray
    evaluations: np.ndarray
    cost: np.ndarray
    best_cost: np.ndarray
    control_points: np.ndarray
    best_control_points: np.ndarray
    melt_temperature: float
    melt_acceptance: float
    melt_rounds: int
    stop_reason: str
    knots: np.ndarray | None = None
    best_knots: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.temperature.shape[0])

    def term(self, name: str) -> np.ndarray:
        """The column of one cost term (see COST_TERMS) over the outer loops."""
        return self.cost[:, COST_TERMS.index(name)]


@dataclass(frozen=True)
class Alternative:
    """The best curve found in one route class between the ends (``Result.alternatives``): the
    curve, its cost terms, its certified clearance, whether it keeps the tolerance, the start it
    was annealed from ("drawn path", "route 2 of 6, length 31.05") and its class's signature
    (the reduced word of reference-ray crossings, ``pipeline/routes.py``; None when unknown)."""

    curve: BSplineCurve
    cost: dict[str, float]
    clearance: float
    feasible: bool
    route: str
    signature: tuple[int, ...] | None = None


@dataclass(frozen=True)
class Result:
    """The outcome of one synthesis.

    curve : the best curve found; cost : its cost terms (COST_TERMS keys);
    clearance : certified minimum signed distance of the continuous curve to all obstacles
        (negative = inside one), exact to 1e-9 of the scene size;
    clearance_parameter : the curve parameter where it occurs (nan without obstacles);
    clearance_obstacle : index into problem.obstacles (-1 without obstacles);
    feasible : clearance >= the problem's tolerance.
    trace : the outer loops of the winning anneal (when the winner is a route class's simplex that
        needed none: the run's best anneal at its control points; empty, stop_reason "no anneal",
        when there is none); anneal_cost : its best total before the polish;
    restarts : (seed, best total) of every anneal run; guard_samples : parameters the clearance
    guarantee added to C_o where the continuous curve broke the tolerance between samples;
    max_curvature, max_curvature_parameter : the largest curvature of the continuous curve and
    the parameter where it occurs (geometry/curvature.py);
    stopped : why the run stopped early ("" when it did not: ``[limits] time`` reached).
    alternatives : the best curve of each of the top route classes (up to ``[anneal] routes``),
        cheapest valid first; the result's own curve is the first when it keeps the tolerance.
    route : the start the result was annealed from; trace_route : the start the anneal of
        ``trace`` ran from when that is another start than ``route`` ("" when it is the same or
        there is none); infeasibility : why no curve keeps the
        tolerance ("" when one does): a proof (no route exists, the widest passage) or the
        escalation steps tried; search_log : one line per search round (starts, anneals, outcome).
    through : how the continuous curve passes each ``[curve] through`` waypoint
        (geometry.waypoints.WaypointHit: point, certified distance, parameter u); feasible needs
        every distance within problem.through_tolerance too.
    corners : the C0 joints of the curve (knots of multiplicity >= its degree), each with its
        parameter and turning angle (``geometry/corners.py``); the curvature is unbounded at
        every one whose angle is not 0.
    """

    curve: BSplineCurve
    cost: dict[str, float]
    clearance: float
    clearance_parameter: float
    clearance_obstacle: int
    evaluations: int
    seconds: float
    seed: int
    trace: Trace
    problem: Problem = field(repr=False)
    anneal_cost: float = float("nan")
    restarts: tuple[tuple[int, float], ...] = ()
    guard_samples: tuple[float, ...] = ()
    max_curvature: float = float("nan")
    max_curvature_parameter: float = float("nan")
    stopped: str = ""
    alternatives: tuple[Alternative, ...] = ()
    route: str = ""
    trace_route: str = ""
    infeasibility: str = ""
    search_log: tuple[str, ...] = ()
    through: tuple[WaypointHit, ...] = ()
    corners: tuple[Corner, ...] = ()

    @property
    def feasible(self) -> bool:
        keeps = bool(self.clearance >= float(self.problem.cost.tolerance))  # a length: make_problem resolved it
        return keeps and not missed(self.through, self.problem.through_tolerance)

    @property
    def initial_curve(self) -> BSplineCurve:
        return self.problem.initial_curve

    def summary_record(self) -> dict[str, Any]:
        """Everything :meth:`summary` says as plain values (``model/summary.py``): the curve's
        length and chord, cost terms, clearance, tolerance, curvature, search, in the problem's units."""
        from splinesynth.model.summary import curve_record

        return curve_record(self)

    def summary(self) -> str:
        """A few lines for the terminal: the curve's length, each cost term, clearance and
        tolerance, maximum curvature, evaluations, seconds, with units."""
        from splinesynth.model.summary import render

        return render(self.summary_record())


SURFACE_COST_TERMS = ("total", "obstacle", "area", "parametric", "curvature")
ALL_COST_TERMS = ("total", "obstacle", "length", "area", "parametric", "curvature")  # a batch's columns


@dataclass(frozen=True)
class SurfaceResult:
    """The outcome of one surface synthesis (``pipeline.surface_synth``).

    surface : the best BSplineSurface found (control_points (nu, nv, 3), outer index along u);
    cost : its terms (SURFACE_COST_TERMS keys; the columns of trace.cost in that order);
    clearance : certified lower bound of the minimum signed distance of the continuous surface to
        all obstacles (negative = inside one); clearance_point : the (u, v) where it occurs;
    clearance_obstacle : index into problem.obstacles (-1 without obstacles);
    trace : the outer loops of the winning anneal; its control_points rows are (L, nu*nv, 3),
        the net flattened u-major (row a*nv + b is control point (a, b));
    problem : the SurfaceProblem (source, config, units, obstacles, cost.tolerance, initial_surface).
    """

    surface: BSplineSurface
    cost: dict[str, float]
    clearance: float
    clearance_point: tuple[float, float]
    clearance_obstacle: int
    evaluations: int
    seconds: float
    seed: int
    trace: Trace
    problem: Any = field(repr=False)
    anneal_cost: float = float("nan")
    restarts: tuple[tuple[int, float], ...] = ()
    stopped: str = ""

    @property
    def feasible(self) -> bool:
        return bool(self.clearance >= self.problem.cost.tolerance)

    @property
    def initial_surface(self) -> BSplineSurface:
        return self.problem.initial_surface

    def summary_record(self) -> dict[str, Any]:
        """Everything :meth:`summary` says as plain values (``model/summary.py``), in the problem's units."""
        from splinesynth.model.summary import surface_record

        return surface_record(self)

    def summary(self) -> str:
        """A few lines for the terminal: the patch, each cost term, clearance and tolerance,
        evaluations, seconds, with units."""
        from splinesynth.model.summary import render

        return render(self.summary_record())


def is_surface_result(result: object) -> TypeIs[SurfaceResult]:
    """True for a surface synthesis outcome (it has ``.surface``), False for a curve's (``.curve``)."""
    return getattr(result, "surface", None) is not None
