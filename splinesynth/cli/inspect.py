"""``splinesynth inspect FILE [--png OUT.png]``: what the importer found in a drawing, per layer
and entity type (contours, holes, obstacles, convex pieces), the path, the units and everything
skipped and why; optionally a picture of obstacles, pieces, the path and the geometry left out
(in its own colour), with the layers the drawing has."""

from __future__ import annotations

import argparse
import warnings
from collections import defaultdict
from pathlib import Path

import numpy as np

from splinesynth.cli.options import add_import_options, add_limit_options, import_options, limits_from
from splinesynth.io.dxf.read import Drawing, DrawingWarning, read_drawing


def add_inspect_parser(subparsers) -> None:
    """Register ``inspect`` with the CLI's subparsers."""
    p = subparsers.add_parser(
        "inspect",
        help="show what a drawing holds: obstacles, holes, pieces, path, skips",
        description="Report what the DXF importer finds in FILE, per layer and entity type.",
    )
    p.add_argument("file", metavar="FILE", help="drawing (.dxf) or mesh (.stl, .obj, .ply, .off)")
    p.add_argument("--png", metavar="OUT.png", help="also draw obstacles, convex pieces and the path")
    add_import_options(p)
    add_limit_options(p, "a drawing beyond one is refused (exit status 2)")
    p.set_defaults(func=run_inspect)


def run_inspect(args: argparse.Namespace) -> int:
    """Print the report (warnings included in it, not repeated on stderr); write the PNG if asked."""
    from splinesynth.io.readers import MESH_SUFFIXES

    if Path(args.file).suffix.lower() in MESH_SUFFIXES:
        return _inspect_mesh(args)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DrawingWarning)
        drawing = read_drawing(args.file, **import_options(args), limits=limits_from(args))
    print(report(drawing))
    if args.png:
        from splinesynth.io.atomic import atomic_path

        with atomic_path(args.png) as tmp:
            draw(drawing, tmp)
        print(f"wrote {args.png}")
    return 0


def _inspect_mesh(args: argparse.Namespace) -> int:
    """The report of a mesh file: its bodies, their convex pieces, the decomposition time."""
    from splinesynth.io.mesh import read_solids, refuse_keep_in

    options = import_options(args)
    refuse_keep_in(args.file, options)
    solids = read_solids(
        args.file, limits=limits_from(args), **({"threshold": options["threshold"]} if "threshold" in options else {})
    )
    lo, hi = solids.bounds
    lines = [
        f"{solids.source}: mesh, units {solids.units}, bounds ({', '.join(map(_fmt, lo))}) -> "
        f"({', '.join(map(_fmt, hi))})",
        f"solid obstacles: {len(solids.obstacles)}, convex pieces: "
        f"{sum(len(o.pieces) for o in solids.obstacles)} ({solids.seconds:.2f} s)",
    ]
    lines += [
        f"  {o.source}: {len(o.outline)} vertices, {0 if o.faces is None else len(o.faces)} triangles, "
        f"{len(o.pieces)} convex pieces"
        for o in solids.obstacles
    ]
    if solids.notes:
        lines += ["", f"warnings ({len(solids.notes)}):"] + [f"  {n}" for n in solids.notes]
    print("\n".join(lines))
    if args.png:
        from splinesynth.io.atomic import atomic_path

        with atomic_path(args.png) as tmp:
            draw_solids(
                solids.obstacles,
                None,
                f"{Path(solids.source).name}: {len(solids.obstacles)} solids, "
                f"{sum(len(o.pieces) for o in solids.obstacles)} convex pieces",
                tmp,
                solids.units,
            )
        print(f"wrote {args.png}")
    return 0


def draw_solids(obstacles, path: np.ndarray | None, title: str, out: Path | str, units: str) -> None:
    """PNG of solid obstacles (shaded meshes) and the path, drawn as the 3D previews are."""
    from splinesynth.io.png import write_png
    from splinesynth.io.preview_frame import DPI, Entry
    from splinesynth.io.preview_spatial import COLORS_3D, Line, scene_pixels
    from splinesynth.io.raster import rgb

    lines = [] if path is None else [Line(np.asarray(path, dtype=float), "#d62728", 1.2, marker="o", marker_size=3)]
    entries = [Entry("obstacles", face=rgb(COLORS_3D["obstacle"]), face_alpha=0.6)] if obstacles else []
    if path is not None:
        entries.append(Entry("path", rgb("#d62728"), 2.5, marker="o", marker_size=6))
    write_png(out, scene_pixels(obstacles, lines, title, units, entries), dpi=DPI)


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def report(drawing: Drawing) -> str:
    """The inspect report as text."""
    u = drawing.units
    unit = "" if u == "unitless" else f" {u}"
    lines = [
        f"{drawing.source}: DXF {drawing.dxfversion}, units {u}"
        + (
            f" (converted from {drawing.drawing_units}, x{_fmt(drawing.scale)})"
            if drawing.scale != 1.0
            else f" ($INSUNITS {drawing.drawing_units})"
            if drawing.drawing_units != u
            else ""
        ),
        f"tolerances: gap {drawing.gap_tolerance:.3g}{unit}, chord {drawing.chord_tolerance:.3g}{unit}; "
        f"obstacle layers {', '.join(drawing.obstacle_layers)}; path layer {drawing.path_layer}",
        "",
        "entities by layer and type:",
    ]
    by_type: dict[tuple[str, str], list[tuple[str, int]]] = defaultdict(list)
    for layer, kind, outcome, n in drawing.entities:
        by_type[(layer, kind)].append((outcome, n))
    width = max([len(f"{layer} / {kind}") for layer, kind in by_type] + [20])
    for (layer, kind), outcomes in sorted(by_type.items()):
        total = sum(n for _, n in outcomes)
        what = ", ".join(f"{n} {o}" for o, n in sorted(outcomes, key=lambda x: -x[1]))
        lines.append(f"  {layer + ' / ' + kind:<{width}} {total:6d}  {what}")
    contours: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    for c in drawing.contours:
        contours[c.layer][1 if c.hole else 0] += 1
    obstacles: dict[str, list[float]] = defaultdict(lambda: [0, 0, 0, 0.0])
    for o in drawing.obstacles:
        row = obstacles[o.layer]
        row[0] += 1
        row[1] += len(o.holes)
        row[2] += len(o.pieces)
        row[3] += o.area if o.dim == 2 else 0.0
    lines += [
        "",
        f"contours: {len(drawing.contours)} "
        f"({sum(c.hole for c in drawing.contours)} holes) on "
        + (", ".join(f"{layer} ({n} outlines, {h} holes)" for layer, (n, h) in sorted(contours.items())) or "no layer"),
        f"obstacles (after the union): {len(drawing.obstacles)}",
    ]
    if obstacles:
        width = max([len(k) for k in obstacles] + [5])
        lines.append(f"  {'layer':<{width}} obstacles  holes  convex pieces  area" + (f" ({u}^2)" if unit else ""))
        for layer, (count, holes, pieces, area) in sorted(obstacles.items()):
            lines.append(f"  {layer:<{width}} {count:9d} {holes:6d} {pieces:14d}  {_fmt(area)}")
    if drawing.keep_in:
        lines.append(f"keep-in: {drawing.keep_in}")
    if drawing.path is None:
        lines.append(f"path: none (no open polyline or LINE on layer {drawing.path_layer}){drawing.path_hint}")
    else:
        path = drawing.path
        lines.append(
            f"path: {drawing.path_source}: {len(path)} vertices, ({', '.join(map(_fmt, path[0]))}) -> "
            f"({', '.join(map(_fmt, path[-1]))})"
        )
    if drawing.unused_share > 0:
        lines.append(f"not used: {100 * drawing.unused_share:.1f}% of the drawn length bounds no region")
    if drawing.skipped:
        lines += ["", f"skipped ({len(drawing.skipped)}):"]
        groups: dict[str, list[str]] = defaultdict(list)
        for label, layer, kind, reason, detail in drawing.skips:
            groups[f"layer {layer}: {kind}: {reason}"].append(label + detail)
        listed = {f"{label} on layer {layer}: {reason}{detail}" for label, layer, _, reason, detail in drawing.skips}
        for item in drawing.skipped:
            if item not in listed:  # an obstacle dropped after the union: no one entity
                groups["dropped after the union"].append(item)
        for key, labels in sorted(groups.items()):
            shown = "; ".join(labels[:3]) + ("; ..." if len(labels) > 3 else "")
            lines.append(f"  {len(labels):5d}  {key}  [{shown}]")
    if drawing.warnings:
        lines += ["", f"warnings ({len(drawing.warnings)}):"] + [f"  {w}" for w in drawing.warnings]
    return "\n".join(lines)


def draw(drawing: Drawing, out: Path | str) -> None:
    """PNG of the obstacles (filled, holes open), their convex pieces (outlined) and the path;
    solid obstacles (a DXF of MESH / polyface entities) in a 3D view."""
    if any(o.dim == 3 for o in drawing.obstacles):
        draw_solids(
            drawing.obstacles,
            drawing.path,
            f"{Path(drawing.source).name}: {len(drawing.obstacles)} solids, "
            f"{sum(len(o.pieces) for o in drawing.obstacles)} convex pieces ({drawing.units})",
            out,
            drawing.units,
        )
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MplPath

    frame = _keep_in_frame(drawing)
    extent = [o.bounds for o in drawing.obstacles if o is not frame] + [
        np.array([u.min(axis=0), u.max(axis=0)]) for u in drawing.unused
    ]
    extent += [] if frame is None else [np.array([h.min(axis=0), h.max(axis=0)]) for h in frame.holes]
    extent += [] if drawing.path is None else [np.array([drawing.path.min(axis=0), drawing.path.max(axis=0)])]
    lo, hi = (
        (np.concatenate(extent).min(axis=0), np.concatenate(extent).max(axis=0))
        if extent
        else (np.zeros(2), np.ones(2))
    )
    width, height = hi - lo + 1e-300
    fig, ax = plt.subplots(figsize=(8, float(np.clip(8 * height / width, 3, 10)) + 0.6), dpi=120)
    for o in drawing.obstacles:
        rings = [o.outline] + list(o.holes)
        verts = [v for r in rings for v in list(r) + [r[0]]]
        codes = [c for r in rings for c in [MplPath.MOVETO] + [MplPath.LINETO] * (len(r) - 1) + [MplPath.CLOSEPOLY]]
        face, edge = ("#e5f0e0", "#2e7d32") if o is frame else ("#d9d9d9", "black")
        ax.add_patch(PathPatch(MplPath(verts, codes), facecolor=face, edgecolor=edge, linewidth=0.8))
        if o is frame:
            continue
        for piece in o.pieces:
            closed = list(piece) + [piece[0]]
            ax.plot([p[0] for p in closed], [p[1] for p in closed], color="#3a78b5", linewidth=0.3)
    for k, line in enumerate(drawing.unused):  # what bounds nothing: left out
        ax.plot(
            line[:, 0],
            line[:, 1],
            color="#ff7f0e",
            linewidth=1.6,
            label="not used (bounds nothing)" if k == 0 else None,
        )
    if drawing.path is not None:
        ax.plot(drawing.path[:, 0], drawing.path[:, 1], color="#d62728", linewidth=1.2, marker="o", markersize=3)
    pad = 0.03 * max(width, height)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    if drawing.unused:
        ax.legend(loc="upper right", fontsize=7)
    ax.set_title(
        f"{Path(drawing.source).name}: {len(drawing.obstacles)} obstacles, "
        f"{sum(len(o.pieces) for o in drawing.obstacles)} convex pieces ({drawing.units})"
        + (f"; {100 * drawing.unused_share:.0f}% of the drawn length not used" if drawing.unused_share > 0.005 else ""),
        fontsize=9,
    )
    fig.text(0.01, 0.01, _layer_legend(drawing), fontsize=6, family="monospace", va="bottom", wrap=True)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    fig.savefig(out, format="png")
    plt.close(fig)


def _keep_in_frame(drawing: Drawing):
    """The obstacle that is the outside of the keep-in region (drawn as a frame), or None."""
    if drawing.keep_in_layer is None:
        return None
    name = f": keep-in {drawing.keep_in_layer}"
    return next((o for o in drawing.obstacles if o.source.endswith(name)), None)


def _layer_legend(drawing: Drawing) -> str:
    """The layers of the drawing, each with its entity count and what became of them."""
    roles: dict[str, set[str]] = defaultdict(set)
    for layer, _, outcome, _ in drawing.entities:
        roles[layer].update(outcome.split("+"))
    parts = [f"{layer} ({n}: {', '.join(sorted(roles.get(layer, {'?'})))})" for layer, n in drawing.layers]
    text, line = "layers: ", ""
    for part in parts:
        if len(line) + len(part) > 150:
            text, line = text + line + "\n        ", ""
        line += part + "  "
    return text + line
