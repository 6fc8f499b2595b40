"""Triangle tessellations of a surface result: binary STL and Wavefront OBJ, and the grid both
(and the DXF MESH, the preview and the run log) use.

The grid: ``grid_size`` samples per direction, equally spaced in the parameter
(``BSplineSurface.sample_parameters``), at least 64 and at least 16 per knot span (plus one), at
most 256. A bicubic Bezier patch thus gets 64 x 64 vertices and 2 * 63 * 63 = 7938 triangles; a
larger net keeps 16 samples across every span (a span is where the surface is one polynomial
piece). Each grid cell is split along its (i, j)-(i+1, j+1) diagonal, wound so the face normal
follows S_u x S_v (``BSplineSurface.tessellate``).

STL: binary, little-endian, float32 as the format holds; the 80-byte header names splinesynth
(and never starts with "solid", which readers take for ASCII); facet normals from the float64
corners, zero for a degenerate triangle (a collapsed edge). OBJ: ``v`` lines with the shortest
decimal that reads back as the same double (Python's repr), ``vt`` lines with the normalized
(u, v) parameters of each vertex, and 1-based ``f v/vt`` triangles.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from splinesynth.errors import ExportError

if TYPE_CHECKING:
    from splinesynth.geometry.surface import BSplineSurface
    from splinesynth.model.result import SurfaceResult

MIN_SAMPLES = 64
SAMPLES_PER_SPAN = 16
MAX_SAMPLES = 256
STL_RECORD = np.dtype([("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])


def _spans(knots: np.ndarray) -> int:
    """The number of nonempty knot intervals (polynomial pieces) of one direction."""
    return int(np.count_nonzero(np.diff(np.unique(knots)) > 0))


def grid_size(surface: BSplineSurface) -> tuple[int, int]:
    """Samples along u and v: max(64, 16 * spans + 1), at most 256, per direction."""

    def count(knots: np.ndarray) -> int:
        return int(min(MAX_SAMPLES, max(MIN_SAMPLES, SAMPLES_PER_SPAN * _spans(knots) + 1)))

    return count(surface.knots_u), count(surface.knots_v)


def surface_mesh(surface: BSplineSurface, size: tuple[int, int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The tessellation: vertices (n_u*n_v, 3) float, u-major, and triangles (T, 3) int64, on the
    ``grid_size`` grid unless ``size`` gives (n_u, n_v)."""
    n_u, n_v = size or grid_size(surface)
    return surface.tessellate(n_u, n_v)


def control_net_lines(control_points: np.ndarray) -> list[np.ndarray]:
    """The control net (nu, nv, 3) as polylines: each row (fixed first index), then each column."""
    net = np.asarray(control_points, dtype=float)
    return [*net, *net.transpose(1, 0, 2)]


def facet_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Unit normals (T, 3) of the triangles (counter-clockwise corners), zero where degenerate."""
    corners = vertices[triangles]
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals (m, 3) of a triangle mesh (zero for a vertex of no triangle)."""
    corners = np.asarray(vertices, dtype=float)[triangles]
    face = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals = np.zeros((len(vertices), 3))
    for k in range(3):
        np.add.at(normals, triangles[:, k], face)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)


def _surface_of(result: SurfaceResult, what: str) -> BSplineSurface:
    surface = getattr(result, "surface", None)
    if surface is None:
        raise ExportError(f"{what} tessellates a surface; this result is a curve (write .dxf, .json, .step or .png)")
    return surface


def write_stl(result: SurfaceResult, path: Path) -> None:
    """Binary STL of the surface's tessellation (see the module notes for the grid)."""
    from splinesynth._version import __version__

    vertices, triangles = surface_mesh(_surface_of(result, "STL"))
    records = np.zeros(len(triangles), dtype=STL_RECORD)
    records["normal"] = facet_normals(vertices, triangles)
    records["corners"] = vertices[triangles]
    header = f"splinesynth {__version__} surface tessellation, {len(triangles)} triangles".encode("ascii")
    with open(path, "wb") as out:
        out.write(header[:80].ljust(80, b" "))
        out.write(np.uint32(len(triangles)).astype("<u4").tobytes())
        out.write(records.tobytes())


def write_obj(result: SurfaceResult, path: Path) -> None:
    """Wavefront OBJ of the surface's tessellation: exact vertices, (u, v) texture coordinates."""
    from splinesynth._version import __version__

    surface = _surface_of(result, "OBJ")
    n_u, n_v = grid_size(surface)
    vertices, triangles = surface_mesh(surface, (n_u, n_v))
    s, t = np.meshgrid(np.linspace(0.0, 1.0, n_u), np.linspace(0.0, 1.0, n_v), indexing="ij")
    faces = triangles + 1
    lines = [
        f"# splinesynth {__version__} surface tessellation: {n_u} x {n_v} grid, {len(triangles)} triangles",
        f"o {Path(result.problem.source).stem if result.problem.source else 'surface'}",
    ]
    lines.extend(f"v {x!r} {y!r} {z!r}" for x, y, z in vertices.tolist())
    lines.extend(f"vt {a!r} {b!r}" for a, b in zip(s.ravel().tolist(), t.ravel().tolist()))
    lines.extend(f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in faces.tolist())
    Path(path).write_text("\n".join(lines) + "\n", encoding="ascii")


def meshes_along(
    surface: BSplineSurface, nets: np.ndarray, size: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The tessellation of many control nets of one surface's knots and orders (e.g. a trace's
    outer loops), with the basis matrices computed once.

    nets : (L, nu*nv, 3) or (L, nu, nv, 3) float. Returns vertices (L, n_u*n_v, 3) and unit
    normals along S_u x S_v (L, n_u*n_v, 3, zero where degenerate), both float32, and the
    triangles (T, 3) int64 shared by all (those of ``surface.tessellate(*size)``)."""
    nets = np.asarray(nets, dtype=float).reshape(-1, surface.n_control_u, surface.n_control_v, 3)
    u, v = surface.sample_parameters(*size)
    bu, bv = surface.basis_matrices(u, v)
    du, _ = surface.basis_matrices(u, v, 1, 0)
    _, dv = surface.basis_matrices(u, v, 0, 1)
    points = np.einsum("ia,labk,jb->lijk", bu, nets, bv, optimize=True)
    normal = np.cross(
        np.einsum("ia,labk,jb->lijk", du, nets, bv, optimize=True),
        np.einsum("ia,labk,jb->lijk", bu, nets, dv, optimize=True),
    )
    length = np.linalg.norm(normal, axis=-1, keepdims=True)
    normal = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
    _, triangles = surface.tessellate(*size)
    count = len(nets)
    return (points.reshape(count, -1, 3).astype(np.float32), normal.reshape(count, -1, 3).astype(np.float32), triangles)
