"""Surface runs (SurfaceResult) and solid obstacles in the run log.

Solid obstacles are one static Mesh3D ``world/obstacles/solids`` (curve and surface runs alike). A
surface run has ``world/initial/{surface,control_net}`` (static),
``world/current/{surface,control_net,control_points}`` and ``world/best/control_net`` per outer
loop, ``world/result/{surface,control_net}`` on the last step, and ``cost/<term>`` for the
SURFACE_COST_TERMS. The per-step surface is a Mesh3D on a SURFACE_GRID x SURFACE_GRID grid whose
triangles are logged once (static) and whose vertex positions and normals go in columns; the
result surface uses the tessellation files' grid (io/tessellation.py). Called from
:func:`.runlog.write_rrd`; pyarrow and rerun's bindings are imported only inside the functions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from splinesynth.io.runlog.band import Strips
from splinesynth.io.runlog.common import (
    COLORS,
    column,
    component,
    described,
    descriptor,
    fixed,
    positions,
    send_series,
    send_text,
    strip_batch,
    time_columns,
)

if TYPE_CHECKING:
    from splinesynth.model.result import SurfaceResult

SURFACE_GRID = 33  # samples per direction of the per-step surface meshes (the result: io/tessellation's grid)


def send_solids(rec, obstacles) -> None:
    """Solid obstacles as one static Mesh3D ``world/obstacles/solids`` (every mesh, its vertices
    and triangles in obstacle order), with per-vertex normals for shading."""
    from splinesynth.io.tessellation import vertex_normals

    solids = [o for o in obstacles if o.dim == 3 and o.faces is not None]
    if not solids:
        return
    offsets = np.cumsum([0] + [len(o.outline) for o in solids])
    vertices = np.concatenate([o.outline for o in solids])
    triangles = np.concatenate([o.faces + k for o, k in zip(solids, offsets)])
    rec.log(
        "world/obstacles/solids",
        mesh(
            vertex_positions=vertices,
            triangle_indices=triangles,
            vertex_normals=vertex_normals(vertices, triangles),
            albedo_factor=(*COLORS["obstacle"], 140),
        ),
        static=True,
    )


def mesh(**fields: Any) -> list:
    """The Mesh3D components of ``fields``: ``vertex_positions``, ``vertex_normals`` (rows of 3
    floats), ``triangle_indices`` (rows of 3 vertex indices), ``albedo_factor`` (an RGB(A) colour),
    converted as rerun converts them (float32, uint32, a packed colour)."""
    import pyarrow as pa

    from splinesynth.io.runlog.native import fixed_size_lists, rgba

    out = []
    for name, value in fields.items():
        d, kind = component("Mesh3D", name)
        array = pa.array([rgba(value)], kind) if name == "albedo_factor" else fixed_size_lists(value, kind)
        out.append(described(d, array))
    return out


def _surface_mesh(surface, size: tuple[int, int] | None, color: tuple[int, ...]) -> list:
    """One surface as a Mesh3D with vertex normals (the tessellation grid unless ``size``)."""
    from splinesynth.io.tessellation import grid_size, meshes_along

    vertices, normals, triangles = meshes_along(surface, surface.control_points[None], size or grid_size(surface))
    return mesh(
        vertex_positions=vertices[0], vertex_normals=normals[0], triangle_indices=triangles, albedo_factor=color
    )


def net_strips(nets: np.ndarray) -> Strips:
    """Control nets (L, nu, nv, 3) as line strips end to end, as ``control_net_lines`` draws each
    net: every row (fixed first index, nv points), then every column (nu points)."""
    count, nu, nv, _ = nets.shape
    rows, columns = nets.reshape(count, nu * nv, 3), nets.transpose(0, 2, 1, 3).reshape(count, nv * nu, 3)
    lengths = np.tile(np.concatenate([np.full(nu, nv), np.full(nv, nu)]), count)
    return Strips(np.concatenate([rows, columns], axis=1).reshape(-1, 3), lengths)


def _net(net: np.ndarray, color: tuple[int, ...], radius: float) -> list:
    """One control net (nu, nv, 3) as the components of a log call (float32 strips, colour, radius)."""
    strips = described(descriptor("LineStrips3D", "strips"), strip_batch(net_strips(np.asarray(net)[None]), 3))
    return [strips, *fixed("LineStrips3D", colors=color, ui_radius=radius)]


def send_surface(rec, result: SurfaceResult) -> None:
    """A surface run: solid obstacles and the initial surface and net (static); per outer loop
    the current surface (Mesh3D: triangles static, vertex positions and normals in columns), the
    current and best control nets (a strip per row and per column) and control points; the
    result surface and net on the last step; cost terms, schedule and the text log."""
    from splinesynth.io.tessellation import meshes_along

    trace, surface = result.trace, result.surface
    nu, nv = surface.n_control_u, surface.n_control_v
    send_solids(rec, result.problem.obstacles)
    initial = result.initial_surface
    rec.log(
        "world/initial/surface",
        _surface_mesh(initial, (SURFACE_GRID, SURFACE_GRID), (*COLORS["initial"], 110)),
        static=True,
    )
    rec.log("world/initial/control_net", _net(initial.control_points, COLORS["initial"], 1.0), static=True)
    count = len(trace)
    steps = np.arange(count, dtype=np.int64)
    evaluations = np.asarray(trace.evaluations, dtype=np.int64)
    if count == 0:
        send_text(rec, result, np.zeros(1, dtype=np.int64))
        return
    times = time_columns(steps, evaluations)
    send_series(rec, result, times)
    vertices, normals, triangles = meshes_along(surface, trace.control_points, (SURFACE_GRID, SURFACE_GRID))
    rec.log(
        "world/current/surface",
        mesh(triangle_indices=triangles, albedo_factor=(*COLORS["current"], 255)),
        static=True,
    )
    rec.send_columns(
        "world/current/surface",
        indexes=times,
        columns=[
            column(d, array, np.full(count, vertices.shape[1]))
            for d, array in mesh(vertex_positions=vertices.reshape(-1, 3), vertex_normals=normals.reshape(-1, 3))
        ],
    )
    for name, points in (("current", trace.control_points), ("best", trace.best_control_points)):
        nets = np.asarray(points, dtype=np.float32).reshape(count, nu, nv, 3)
        rec.log(
            f"world/{name}/control_net",
            fixed("LineStrips3D", colors=COLORS[name], ui_radius=1.0),
            static=True,
        )
        strips = column(descriptor("LineStrips3D", "strips"), strip_batch(net_strips(nets), 3), np.full(count, nu + nv))
        rec.send_columns(f"world/{name}/control_net", indexes=times, columns=[strips])
    rec.log(
        "world/current/control_points",
        fixed("Points3D", colors=COLORS["current"], ui_radius=3.0),
        static=True,
    )
    points = positions(np.asarray(trace.control_points).reshape(-1, 3), 3)
    rec.send_columns(
        "world/current/control_points",
        indexes=times,
        columns=[column(descriptor("Points3D", "positions"), points, np.full(count, nu * nv))],
    )
    rec.set_time("step", sequence=int(steps[-1]))
    rec.set_time("evaluations", sequence=int(evaluations[-1]))
    rec.log("world/result/surface", _surface_mesh(surface, None, (*COLORS["result"], 255)))
    rec.log("world/result/control_net", _net(surface.control_points, COLORS["result"], 0.75))
    send_text(rec, result, evaluations)
