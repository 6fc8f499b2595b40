"""Write the sample design directory data/designs/ for `splinesynth batch` (and `make batch`).

Re-runnable and deterministic (ezdxf's fixed metadata: no timestamps or GUIDs), small on purpose:
each design anneals in well under a second. The tree exercises every discovery rule:

- brackets/ has a folder default ``splinesynth.toml``; bracket_c has its own sidecar instead;
  brackets/mounts/ has no default of its own, so the nearest one above (brackets/) applies;
  MOUNT_2.DXF has an upper-case extension.
- ducts/ has sidecars and no folder default (duct_3 runs on the built-in defaults).
- harness/ has a folder default with the geometric schedule; route_3's obstacles are well clear
  of its chord (an easy part: feasible for any sensible annealer).
- broken/ fails on purpose: no path on layer PATH; a sidecar with an unknown key; a path whose
  end lies inside an obstacle (the run finishes but is infeasible).
- solids/cover.stl is a mesh design: a 3D curve past a tetrahedron, its ends in cover.toml.

Obstacles are closed LWPOLYLINEs on layer OBSTACLES, the path an open LWPOLYLINE on PATH. Units: mm.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import ezdxf

HERE = Path(__file__).resolve().parent / "designs"

Point = tuple[float, float]


def box(x: float, y: float, w: float, h: float) -> list[Point]:
    """An axis-aligned rectangle with its lower-left corner at (x, y)."""
    return [(x, y), (x + w, y), (x + w, y + h), (x, y + h)]


def ngon(cx: float, cy: float, r: float, n: int, turn: float = 0.0) -> list[Point]:
    """A regular n-gon (convex) of circumradius r, rotated by ``turn`` radians."""
    return [
        (
            round(cx + r * math.cos(turn + 2 * math.pi * i / n), 6),
            round(cy + r * math.sin(turn + 2 * math.pi * i / n), 6),
        )
        for i in range(n)
    ]


BRACKETS = dict(
    curve=dict(order=4, control_points=6),
    cost=dict(K1=200.0, K2=30.0, K3=5.0, K4=1.0, tolerance=0.5, inside="constant"),
    anneal=dict(eps_max=1.0),
)
HARNESS = dict(
    curve=dict(order=3, control_points=6),
    cost=dict(K1=150.0, K2=30.0, K3=2.0, K4=1.0, tolerance="3%"),
    anneal=dict(schedule="geometric", alpha=0.85, seed=9725),
)

# relative path -> drawing (obstacles, path, path layer) and an optional sidecar
DESIGNS: dict[str, dict] = {
    "brackets/bracket_a.dxf": dict(obstacles=[box(6, 2, 4, 6)], path=[(0, 4), (16, 5)]),
    "brackets/bracket_b.dxf": dict(obstacles=[box(4, 0, 3, 5), ngon(12, 6, 2.5, 6)], path=[(0, 3), (18, 4)]),
    "brackets/bracket_c.dxf": dict(
        obstacles=[box(8, 8, 8, 8)],
        path=[(2, 13), (22, 19)],
        sidecar=dict(
            curve=dict(order=4, control_points=4, knots="bezier"),
            cost=dict(K1=75.0, K2=30.0, K3=1.0, K4=1.0, tolerance=1.0, inside="constant"),
            anneal=dict(eps_max=1.0, seed=29),
        ),
    ),
    "brackets/mounts/mount_1.dxf": dict(obstacles=[ngon(8, 3, 3, 5, 0.3)], path=[(0, 2), (16, 3)]),
    "brackets/mounts/MOUNT_2.DXF": dict(obstacles=[box(3, -2, 2, 5), box(9, 1, 2, 5)], path=[(0, 0), (14, 2)]),
    "ducts/duct_1.dxf": dict(
        obstacles=[box(6, 2, 5, 7), ngon(18, 9, 3, 4, 0.4), ngon(27, 4, 3, 5)],
        path=[(0, 4), (34, 5)],
        sidecar=dict(
            curve=dict(order=4, control_points=7),
            cost=dict(K1=200.0, K2=30.0, K3=5.0, K4=1.0, tolerance=1.0, inside="constant"),
            anneal=dict(eps_max=1.0),
        ),
    ),
    "ducts/duct_2.dxf": dict(
        obstacles=[ngon(8, 5, 3, 4), box(15, 6, 5, 10), ngon(26, 5, 2.5, 3)],
        path=[(0, 5), (33, 8)],
        sidecar=dict(
            curve=dict(order=4, control_points=7, knots=[0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2]),
            cost=dict(K1=200.0, K2=30.0, K3=5.0, K4=1.0, tolerance=1.0, inside="constant"),
            anneal=dict(eps_max=1.0, seed=462383),
        ),
    ),
    "ducts/duct_3.dxf": dict(
        obstacles=[box(5, 1, 3, 3), box(12, 3, 3, 3)], path=[(0, 2), (5, 6), (10, 6), (15, 7), (20, 3)]
    ),
    "harness/route_1.dxf": dict(obstacles=[ngon(6, 0, 2, 8), ngon(14, 2, 2, 8)], path=[(0, 1), (20, 1)]),
    "harness/route_2.dxf": dict(
        obstacles=[box(4, -1, 2, 4), box(6, 1, 4, 2), ngon(15, 0, 2, 6)], path=[(0, 1), (20, 0)]
    ),
    "harness/route_3.dxf": dict(obstacles=[box(6, 4, 3, 3), box(12, -7, 3, 3)], path=[(0, 0), (20, 0)]),
    "broken/no_path.dxf": dict(obstacles=[box(4, 0, 4, 4)], path=[(0, 2), (12, 2)], path_layer="ROUTE"),
    "broken/bad_key.dxf": dict(
        obstacles=[box(4, 0, 4, 4)], path=[(0, 2), (12, 2)], sidecar=dict(cost=dict(K1=100.0, K9=1.0))
    ),
    "broken/end_inside.dxf": dict(obstacles=[box(4, 0, 3, 4), box(10, 0, 4, 4)], path=[(0, 2), (12, 2)]),
}

# solids/cover.stl: a tetrahedron, ASCII STL
COVER = [
    ((0, 0, 0), (1, 0, 0), (0, 1, 0)),
    ((0, 0, 0), (0, 0, 1), (1, 0, 0)),
    ((0, 0, 0), (0, 1, 0), (0, 0, 1)),
    ((1, 0, 0), (0, 0, 1), (0, 1, 0)),
]

COVER_ROUTE = dict(curve=dict(start=[-0.5, 0.3, 0.3], end=[1.5, 0.3, 0.3], control_points=6), cost=dict(tolerance=0.1))


def toml_value(value) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return repr(value)


def toml_text(settings: dict, title: str) -> str:
    lines = [f"# {title}"]
    for section, values in settings.items():
        lines.append(f"\n[{section}]")
        lines += [f"{key} = {toml_value(value)}" for key, value in values.items()]
    return "\n".join(lines) + "\n"


def write_drawing(path: Path, design: dict) -> None:
    doc = ezdxf.new("R2000", units=ezdxf.units.MM)
    layer = design.get("path_layer", "PATH")
    doc.layers.add("OBSTACLES", color=5)
    doc.layers.add(layer, color=3)
    msp = doc.modelspace()
    for outline in design["obstacles"]:
        msp.add_lwpolyline([tuple(map(float, p)) for p in outline], close=True, dxfattribs={"layer": "OBSTACLES"})
    msp.add_lwpolyline([tuple(map(float, p)) for p in design["path"]], dxfattribs={"layer": layer})
    path.parent.mkdir(parents=True, exist_ok=True)
    doc.saveas(path)


def write_stl(path: Path) -> None:
    lines = ["solid cover"]
    for triangle in COVER:
        lines += ["  facet normal 0 0 0", "    outer loop"]
        lines += [f"      vertex {x} {y} {z}" for x, y, z in triangle]
        lines += ["    endloop", "  endfacet"]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines + ["endsolid cover"]) + "\n", encoding="ascii")


def main(out: Path = HERE) -> None:
    """Write the tree into ``out`` (default: data/designs beside this script)."""
    ezdxf.options.write_fixed_meta_data_for_testing = True  # no timestamps or GUIDs: reproducible files
    for rel, design in DESIGNS.items():
        path = out / rel
        write_drawing(path, design)
        if "sidecar" in design:
            path.with_suffix(".toml").write_text(
                toml_text(design["sidecar"], f"sidecar of {path.name}"), encoding="utf-8"
            )
    (out / "brackets" / "splinesynth.toml").write_text(
        toml_text(BRACKETS, "folder default for brackets/ and below"), encoding="utf-8"
    )
    (out / "harness" / "splinesynth.toml").write_text(
        toml_text(HARNESS, "folder default for harness/: quadratic, geometric cooling"), encoding="utf-8"
    )
    write_stl(out / "solids" / "cover.stl")
    (out / "solids" / "cover.toml").write_text(
        toml_text(COVER_ROUTE, "sidecar of cover.stl: the ends of a 3D curve"), encoding="utf-8"
    )
    print(f"wrote {len(DESIGNS) + 1} designs under {out}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE)
