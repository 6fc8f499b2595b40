"""Hard planar scenes for the route-quality report (issue 14): each has several route classes, and
the cheapest one is not the one a single anneal from the chord finds.

Every scene is a ``make_problem``-ready tuple of obstacles, the path (the two ends: start on the
chord) and settings; ``problem(name)`` builds it. The paper's fig09 and fig12 come from
``data/paper`` like any drawing.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

import splinesynth as ss

ROOT = Path(__file__).resolve().parents[1]


def box(x0: float, y0: float, x1: float, y1: float, name: str) -> ss.Obstacle:
    return ss.Obstacle.from_polygon([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], source=name)


def slalom() -> tuple[list[ss.Obstacle], list, dict]:
    """Six boxes across the chord, alternately hanging from above and standing from below: the
    weave between them is short, going round all of them is long."""
    boxes = []
    for i in range(6):
        x = 4.0 + 4.5 * i
        y0, y1 = (-1.5, 7.0) if i % 2 == 0 else (-7.0, 1.5)
        boxes.append(box(x, y0, x + 1.5, y1, f"box {i + 1}"))
    return boxes, [(0.0, 0.0), (30.0, 0.0)], {"curve": {"control_points": 12}, "cost": {"tolerance": 0.5}}


def wall_with_gaps() -> tuple[list[ss.Obstacle], list, dict]:
    """A wall across the chord with three gaps, none on the chord."""
    cuts = [(-12.0, -7.5), (-5.5, 1.0), (3.0, 7.0), (9.0, 14.0)]  # wall pieces between the gaps
    walls = [box(14.0, lo, 16.0, hi, f"wall {i + 1}") for i, (lo, hi) in enumerate(cuts)]
    return walls, [(0.0, 4.0), (30.0, -3.0)], {"curve": {"control_points": 8}, "cost": {"tolerance": 0.5}}


def clutter(seed: int = 7, count: int = 32) -> tuple[list[ss.Obstacle], list, dict]:
    """``count`` random convex polygons (5-7 vertices) scattered between the ends without overlap."""
    rng = np.random.default_rng(seed)
    obstacles: list[ss.Obstacle] = []
    centres: list[np.ndarray] = []
    radii: list[float] = []
    while len(obstacles) < count:
        c = rng.uniform([3.0, -10.0], [27.0, 10.0])
        r = float(rng.uniform(0.6, 1.3))
        if any(np.linalg.norm(c - d) < r + q + 1.0 for d, q in zip(centres, radii)):
            continue
        angles = np.sort(rng.uniform(0, 2 * np.pi, rng.integers(5, 8)))
        ring = c + r * np.column_stack([np.cos(angles), np.sin(angles)])
        obstacles.append(ss.Obstacle.from_polygon(ring, source=f"piece {len(obstacles) + 1}"))
        centres.append(c)
        radii.append(r)
    return obstacles, [(0.0, 0.0), (30.0, 0.0)], {"curve": {"control_points": 10}, "cost": {"tolerance": 0.4}}


def cup() -> tuple[list[ss.Obstacle], list, dict]:
    """A U-shaped obstacle opening toward the start, the chord running into it: the route goes
    round the cup; a curve that cuts its 3-wide base between the samples is not a route."""
    outline = [(8.0, -5.0), (14.0, -5.0), (14.0, 5.0), (8.0, 5.0), (8.0, 4.0), (11.0, 4.0), (11.0, -4.0), (8.0, -4.0)]
    return (
        [ss.Obstacle.from_polygon(outline, source="cup")],
        [(0.0, 0.0), (24.0, 0.0)],
        {"curve": {"control_points": 7}, "cost": {"tolerance": 0.5}},
    )


def grid() -> tuple[list[ss.Obstacle], list, dict]:
    """A 3 x 3 grid of blocks between the ends, corridors between them, the chord through the middle
    row's blocks."""
    blocks = [
        box(6.0 + 7.0 * i, -8.0 + 6.0 * j, 10.0 + 7.0 * i, -4.5 + 6.0 * j, f"block {3 * i + j + 1}")
        for i in range(3)
        for j in range(3)
    ]
    return blocks, [(0.0, -0.5), (30.0, 0.5)], {"curve": {"control_points": 8}, "cost": {"tolerance": 0.5}}


SCENES: dict[str, Callable[[], tuple[list[ss.Obstacle], list, dict]]] = {
    "slalom": slalom,
    "wall": wall_with_gaps,
    "clutter": clutter,
    "cup": cup,
    "grid": grid,
}
PAPER = ("fig09", "fig12")


def problem(name: str, **overrides: dict) -> ss.Problem:
    """The problem of a scene (a name of SCENES or PAPER), with settings overrides by section."""
    if name in PAPER:
        return ss.load_problem(ROOT / "data" / "paper" / f"{name}.dxf", **overrides)
    obstacles, path, settings = SCENES[name]()
    merged = {
        section: {**settings.get(section, {}), **overrides.get(section, {})} for section in {*settings, *overrides}
    }
    return ss.make_problem(obstacles, path, merged, where=name)
