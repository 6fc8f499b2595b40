"""A surface synthesis problem: solid obstacles + the initial B-spline patch (``[surface]``) +
the cost weights and schedule shared with curves (``[cost]``, ``[anneal]``, ``[limits]``)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from splinesynth.errors import InputError
from splinesynth.geometry.bspline import make_knots
from splinesynth.geometry.obstacles import Obstacle
from splinesynth.geometry.surface import BSplineSurface
from splinesynth.model.settings import (
    AnnealSettings,
    CostSettings,
    LimitsSettings,
    curvature_bound,
    resolve_length,
    validate_settings,
)
from splinesynth.model.surface_settings import SurfaceSettings


@dataclass(frozen=True)
class SurfaceProblem:
    """Everything a surface run needs; ``cost.tolerance`` and ``anneal.eps_max`` are lengths
    (percentages are of ``chord``, the longer diagonal of the corners)."""

    obstacles: tuple[Obstacle, ...]
    initial_surface: BSplineSurface
    cost: CostSettings = field(default_factory=CostSettings)
    anneal: AnnealSettings = field(default_factory=AnnealSettings)
    edges: str = "sliding"
    samples_u: int = 13
    samples_v: int = 13
    source: str | None = None
    source_hash: str | None = None
    config: str | None = None
    units: str = "unitless"
    limits: LimitsSettings = field(default_factory=LimitsSettings)

    @property
    def corners(self) -> np.ndarray:
        """(4, 3): the fixed corners at (u, v) = (0, 0), (1, 0), (1, 1), (0, 1)."""
        return corners_of(self.initial_surface.control_points)

    @property
    def chord(self) -> float:
        c = self.corners
        return float(max(np.linalg.norm(c[2] - c[0]), np.linalg.norm(c[3] - c[1])))

    @property
    def dim(self) -> int:
        return 3

    def settings(self) -> dict[str, dict[str, Any]]:
        """The resolved settings as plain dicts, for reports and the STEP-like JSON."""
        s = self.initial_surface
        surface = {
            "order_u": s.order_u,
            "order_v": s.order_v,
            "control_points_u": s.n_control_u,
            "control_points_v": s.n_control_v,
            "knots_u": s.knots_u.tolist(),
            "knots_v": s.knots_v.tolist(),
            "edges": self.edges,
            "samples_u": self.samples_u,
            "samples_v": self.samples_v,
        }
        return {"surface": surface, "cost": dataclasses.asdict(self.cost), "anneal": dataclasses.asdict(self.anneal)}


def corners_of(net: np.ndarray) -> np.ndarray:
    """The corner points of a control net (nu, nv, 3), counter-clockwise in (u, v)."""
    return np.array([net[0, 0], net[-1, 0], net[-1, -1], net[0, -1]])


def bilinear_net(corners: np.ndarray, u: int | np.ndarray, v: int | np.ndarray) -> np.ndarray:
    """(len(u), len(v), 3): points of the bilinear patch of the corners at parameters u, v in
    [0, 1] (a count: evenly spread)."""
    u = np.linspace(0.0, 1.0, u) if isinstance(u, (int, np.integer)) else np.asarray(u, dtype=float)
    v = np.linspace(0.0, 1.0, v) if isinstance(v, (int, np.integer)) else np.asarray(v, dtype=float)
    u, v = u[:, None, None], v[None, :, None]
    c00, c10, c11, c01 = corners
    return (1 - u) * (1 - v) * c00 + u * (1 - v) * c10 + u * v * c11 + (1 - u) * v * c01


def greville(knots: np.ndarray, order: int) -> np.ndarray:
    """The Greville abscissae of the knots mapped to [0, 1]: control points there make the
    B-spline reproduce a linear function with its own parametrization (linear precision)."""
    knots = np.asarray(knots, dtype=float)
    n = knots.size - order
    xi = np.array([knots[a + 1 : a + order].mean() for a in range(n)]) if order > 1 else knots[:n]
    return (xi - knots[order - 1]) / (knots[n] - knots[order - 1])


def onto_edges(net: np.ndarray) -> np.ndarray:
    """The net with every non-corner boundary point projected onto the line joining its edge's
    two corners (where sliding points live)."""
    net = net.copy()
    for row in (np.s_[0, :], np.s_[-1, :], np.s_[:, 0], np.s_[:, -1]):
        edge = net[row]
        a, b = edge[0], edge[-1]
        axis = (b - a) / np.linalg.norm(b - a)
        edge[1:-1] = a + np.outer((edge[1:-1] - a) @ axis, axis)
        net[row] = edge
    return net


def _knots(spec, n_control: int, order: int, name: str) -> np.ndarray:
    """One direction's knot vector, or InputError naming the setting."""
    try:
        return make_knots(spec, n_control, order)
    except InputError as exc:
        raise InputError(f"{name}: {exc}") from None


def _check_sliding_net(net: np.ndarray, where: str) -> None:
    """A given net with sliding edges: its boundary points must lie on the segments joining the
    corners (where they can slide); a curved boundary needs edges = "fixed"."""
    scale = float(np.abs(net).max()) or 1.0
    for name, edge in (("u = 0", net[0, :]), ("u = 1", net[-1, :]), ("v = 0", net[:, 0]), ("v = 1", net[:, -1])):
        a, b = edge[0], edge[-1]
        length = float(np.linalg.norm(b - a))
        axis = (b - a) / length
        along = (edge[1:-1] - a) @ axis
        off = np.linalg.norm(edge[1:-1] - a - np.outer(along, axis), axis=1)
        if np.any(off > 1e-9 * scale) or np.any(along <= 0) or np.any(along >= length):
            raise InputError(
                f"{where}: [surface] control_net: the edge {name} is not on the segment joining its "
                f'corners, where sliding points live; set edges = "fixed" to keep it as a boundary curve'
            )


def make_surface_problem(
    obstacles: Sequence[Obstacle],
    settings: Mapping[str, Mapping[str, Any]],
    *,
    source: str | None = None,
    source_hash: str | None = None,
    config: str | None = None,
    units: str = "unitless",
    where: str = "problem",
) -> SurfaceProblem:
    """Build a SurfaceProblem from solid obstacles and the settings (``[surface]`` required);
    InputError naming the settings file for a ``[cost] tube_diameter`` (a curve's tube only)."""
    settings = validate_settings(settings, where)
    if settings.get("cost", {}).get("tube_diameter") is not None:
        raise InputError(
            f"{config or where}: [cost] tube_diameter applies to curves (a tube's centreline); this is a surface "
            "problem ([surface] is set): remove tube_diameter or the [surface] section"
        )
    s = SurfaceSettings(**settings.get("surface", {}))
    if obstacles and any(o.dim != 3 for o in obstacles):
        raise InputError(f"{where}: a surface needs solid obstacles (an STL/OBJ/PLY/OFF mesh), not a planar drawing")
    if s.control_net is not None and s.corners is not None:
        raise InputError(f"{where}: [surface] give corners or a control_net, not both (the net's corners are its own)")
    if s.control_net is not None:
        net = np.array(s.control_net, dtype=float)
        for key, count in (("control_points_u", net.shape[0]), ("control_points_v", net.shape[1])):
            if getattr(s, key) not in (None, count):
                raise InputError(f"{where}: [surface] {key} = {getattr(s, key)} but control_net has {count}")
        counts = net.shape[:2]
    elif s.corners is not None:
        counts = (s.control_points_u or s.order_u, s.control_points_v or s.order_v)
    else:
        raise InputError(f"{where}: [surface] needs corners (4 points) or a control_net")
    knots_u, knots_v = (
        _knots(spec, n, order, f"{where}: [surface] {name}")
        for spec, n, order, name in (
            (s.knots_u, counts[0], s.order_u, "knots_u"),
            (s.knots_v, counts[1], s.order_v, "knots_v"),
        )
    )
    if s.control_net is None:  # at the Greville abscissae the start is the bilinear patch, parametrized as it
        net = bilinear_net(np.array(s.corners), greville(knots_u, s.order_u), greville(knots_v, s.order_v))
    corners = corners_of(net)
    for i, j in ((0, 1), (1, 2), (2, 3), (3, 0)):
        if np.linalg.norm(corners[i] - corners[j]) == 0.0:
            raise InputError(f"{where}: [surface] corners {i + 1} and {j + 1} coincide")
    if s.edges == "sliding":
        if s.control_net is not None:
            _check_sliding_net(net, where)
        net = onto_edges(net)
    try:
        surface = BSplineSurface(net, s.order_u, s.order_v, knots_u, knots_v)
    except InputError as exc:
        raise InputError(f"{where}: [surface] {exc}") from None
    problem = SurfaceProblem(
        tuple(obstacles),
        surface,
        CostSettings(**settings.get("cost", {})),
        AnnealSettings(**settings.get("anneal", {})),
        s.edges,
        s.samples_u,
        s.samples_v,
        source,
        source_hash,
        config,
        units,
        LimitsSettings(**settings.get("limits", {})),
    )
    if problem.chord == 0.0:
        raise InputError(f"{where}: [surface] both diagonals of the corners have zero length")
    cost = dataclasses.replace(problem.cost, tolerance=resolve_length(problem.cost.tolerance, problem.chord))
    cost = curvature_bound(cost, settings.get("cost", {}), where)
    anneal = dataclasses.replace(problem.anneal, eps_max=resolve_length(problem.anneal.eps_max, problem.chord))
    return dataclasses.replace(problem, cost=cost, anneal=anneal)
