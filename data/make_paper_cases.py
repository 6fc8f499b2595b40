"""Write our versions of the paper's experiments (PAPER section 6) as DXF + TOML sidecar into
data/paper/. Re-runnable: the output is deterministic and committed.

Obstacles are closed LWPOLYLINEs on layer OBSTACLES; the path is an open LWPOLYLINE on layer PATH
(its ends fixed, its vertices the initial control polygon). Units: mm. Fig. 15 (the surface) is a
block as a binary STL beside a TOML whose [surface] section names the patch's corners."""

from __future__ import annotations

import struct
import sys
from pathlib import Path

import ezdxf
import numpy as np

HERE = Path(__file__).resolve().parent / "paper"

BOX = [(8, 8), (16, 8), (16, 16), (8, 16)]
START, END = np.array([2.0, 13.0]), np.array([22.0, 19.0])

# Figs. 9-11: seven control points past several convex obstacles.
SCENE_9 = [
    [(6, 2), (11, 2), (11, 9), (6, 9)],
    [(14, 8), (19, 5), (22, 10), (18, 14)],
    [(25, 0), (30, 0), (31, 6), (27.5, 9), (24, 6)],
]
# Figs. 12-14: another obstacle set.
SCENE_12 = [
    [(5, 3), (10, 1), (12, 6), (7, 9)],
    [(15, 6), (20, 6), (20, 16), (15, 16)],
    [(24, 2), (29, 4), (26, 9)],
]

CASES = {
    "fig05": dict(
        title="Table 1 case A: cubic Bezier, one obstacle, interior points on the chord",
        obstacles=[BOX],
        path=[START, END],
        curve=dict(order=4, control_points=4, knots="bezier"),
        cost=dict(
            K1=75.0, K2=30.0, K3=1.0, K4=1.0, K5=0.0, tolerance=1.0, samples=31, inside="constant", scale="paper"
        ),
        anneal=dict(eps_max=1.0),
    ),
    "fig06": dict(
        title="Table 1 case B: as fig05, interior points displaced 3 units toward the local minimum",
        obstacles=[BOX],
        path=[START, START + (END - START) / 3 - [0, 3], START + 2 * (END - START) / 3 - [0, 3], END],
        curve=dict(order=4, knots="bezier"),
        cost=dict(
            K1=75.0, K2=30.0, K3=1.0, K4=1.0, K5=0.0, tolerance=1.0, samples=31, inside="constant", scale="paper"
        ),
        anneal=dict(eps_max=1.0),
    ),
    "fig08": dict(
        title="Fig. 8: fig05 with the curvature term, K5 = 1",
        obstacles=[BOX],
        path=[START, END],
        curve=dict(order=4, control_points=4, knots="bezier"),
        cost=dict(
            K1=75.0, K2=30.0, K3=1.0, K4=1.0, K5=1.0, tolerance=1.0, samples=31, inside="constant", scale="paper"
        ),
        anneal=dict(eps_max=1.0),
    ),
    "fig09": dict(
        title="Figs. 9-10: uniform cubic B-spline, 7 control points, several obstacles, chord start",
        obstacles=SCENE_9,
        path=[(0.0, 4.0), (34.0, 5.0)],
        curve=dict(order=4, control_points=7, knots="clamped"),
        cost=dict(
            K1=200.0, K2=30.0, K3=5.0, K4=1.0, K5=0.0, tolerance=1.0, samples=31, inside="constant", scale="paper"
        ),
        anneal=dict(eps_max=1.0),
    ),
    "fig11": dict(
        title="Fig. 11: fig09 from a start perturbed by hand toward the route under the obstacles",
        obstacles=SCENE_9,
        path=[(0.0, 4.0), (5.0, 0.0), (11.0, -1.5), (17.0, 1.0), (23.0, -1.5), (29.0, -2.5), (34.0, 5.0)],
        curve=dict(order=4, knots="clamped"),
        cost=dict(
            K1=200.0, K2=30.0, K3=5.0, K4=1.0, K5=0.0, tolerance=1.0, samples=31, inside="constant", scale="paper"
        ),
        anneal=dict(eps_max=1.0),
    ),
    "fig12": dict(
        title="Figs. 12-13: uniform cubic B-spline, another obstacle set",
        obstacles=SCENE_12,
        path=[(0.0, 5.0), (33.0, 8.0)],
        curve=dict(order=4, control_points=7, knots="clamped"),
        cost=dict(
            K1=200.0, K2=30.0, K3=5.0, K4=1.0, K5=0.0, tolerance=1.0, samples=31, inside="constant", scale="paper"
        ),
        anneal=dict(eps_max=1.0),
    ),
    "fig14": dict(
        title="Fig. 14: fig12 with the interior knot repeated 3 times (a slope discontinuity)",
        obstacles=SCENE_12,
        path=[(0.0, 5.0), (33.0, 8.0)],
        curve=dict(order=4, control_points=7, knots=[0, 0, 0, 0, 1, 1, 1, 2, 2, 2, 2]),
        cost=dict(
            K1=200.0, K2=30.0, K3=5.0, K4=1.0, K5=0.0, tolerance=1.0, samples=31, inside="constant", scale="paper"
        ),
        anneal=dict(eps_max=1.0),
    ),
}


def toml_value(value) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return repr(value)


def write_case(name: str, case: dict, folder: Path = HERE) -> None:
    doc = ezdxf.new("R2000", units=ezdxf.units.MM)
    doc.layers.add("OBSTACLES", color=5)
    doc.layers.add("PATH", color=3)
    msp = doc.modelspace()
    for outline in case["obstacles"]:
        msp.add_lwpolyline([tuple(map(float, p)) for p in outline], close=True, dxfattribs={"layer": "OBSTACLES"})
    msp.add_lwpolyline([tuple(map(float, p)) for p in case["path"]], dxfattribs={"layer": "PATH"})
    doc.saveas(folder / f"{name}.dxf")
    write_sidecar(folder / f"{name}.toml", case, ("curve", "cost", "anneal"))


def write_sidecar(path: Path, case: dict, sections: tuple[str, ...]) -> None:
    """The case's TOML sidecar: its title as a comment, then the sections in this order."""
    lines = [f"# {case['title']}"]
    for section in sections:
        lines.append(f"\n[{section}]")
        lines += [f"{key} = {toml_value(value)}" for key, value in case[section].items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


# Figs. 15-16: a bicubic Bezier patch over a block; the 4 interior control points free, the 8
# edge ones sliding on the lines joining the corners (PAPER section 6).
BLOCK = ((3.0, 3.0, -3.0), (7.0, 7.0, 1.0))  # lower and upper corner, mm
SURFACE_CASE = dict(
    title="Figs. 15-16: bicubic Bezier patch over a block, interior points free, edge points sliding",
    surface=dict(
        order_u=4,
        order_v=4,
        control_points_u=4,
        control_points_v=4,
        knots_u="bezier",
        knots_v="bezier",
        corners=[[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 10.0, 0.0], [0.0, 10.0, 0.0]],
        edges="sliding",
        samples_u=13,
        samples_v=13,
    ),
    cost=dict(K1=200.0, K2=30.0, K3=1.0, K4=1.0, K5=0.0, tolerance=0.5),
    anneal=dict(eps_max=1.0, restarts=2),
)


def box_triangles(lower, upper) -> np.ndarray:
    """(12, 3, 3): the box's faces as triangles, counter-clockwise seen from outside."""
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    corner = lambda i: np.where([(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1], hi, lo)  # noqa: E731
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    return np.array(
        [[corner(a), corner(b), corner(c)] for q in quads for a, b, c in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))]
    )


def write_binary_stl(path: Path, triangles: np.ndarray, header: bytes) -> None:
    """Binary STL: 80-byte header, count, then normal + 3 corners (float32) + 2 spare bytes per facet."""
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    out = [header.ljust(80, b" ")[:80], struct.pack("<I", len(triangles))]
    for n, tri in zip(normals, triangles):
        out.append(struct.pack("<12f", *n, *tri.ravel()) + b"\0\0")
    path.write_bytes(b"".join(out))


def write_surface_case(name: str, case: dict, folder: Path = HERE) -> None:
    write_binary_stl(folder / f"{name}.stl", box_triangles(*BLOCK), b"splinesynth fig15 block, mm")
    write_sidecar(folder / f"{name}.toml", case, ("surface", "cost", "anneal"))


def main(folder: Path = HERE) -> None:
    ezdxf.options.write_fixed_meta_data_for_testing = True  # no timestamps or GUIDs: reproducible files
    folder.mkdir(parents=True, exist_ok=True)
    for name, case in CASES.items():
        write_case(name, case, folder)
        print(f"wrote {folder / name}.dxf/.toml")
    write_surface_case("fig15", SURFACE_CASE, folder)
    print(f"wrote {folder / 'fig15'}.stl/.toml")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE)
