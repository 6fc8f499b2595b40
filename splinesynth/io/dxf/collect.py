"""The walk over a drawing's modelspace, sorting what it meets: the shapes of the obstacle layers
and of the keep-in layer, the pieces on the path layer, the waypoints (POINTs on PATH_THROUGH), solid meshes, and for the messages the
entities per layer and the open curves on other layers (which could have been the path)."""

from __future__ import annotations

from collections import Counter

import numpy as np

from splinesynth.errors import InputError
from splinesynth.io.dxf.entities import Damage, Found, Shape, Skip, convert, finite, one_line, walk
from splinesynth.io.dxf.path import PATH_TYPES, path_vertices
from splinesynth.io.dxf.solids import is_solid, mesh_arrays
from splinesynth.io.dxf.tally import Tally
from splinesynth.io.dxf.waypoints import THROUGH_LAYER, waypoint_location
from splinesynth.model.settings import LimitsSettings, check


class Collected:
    """The walk over the modelspace: shapes of the obstacle layers and of the keep-in layer, path
    pieces (WCS (m, 3)), solid meshes (vertices, triangles, entity), entities per layer, and the
    open curves on other layers (for the hint when the path is missing)."""

    def __init__(self, path_layer: str, keep_in_layer: str | None, is_obstacle, accept_damaged: bool = False):
        self.accept_damaged = accept_damaged
        self.path_key = path_layer.casefold()
        self.keep_key = keep_in_layer.casefold() if keep_in_layer else None
        self.keep_in_name = keep_in_layer
        self.is_obstacle = is_obstacle
        self.shapes: list[tuple[Shape, Found]] = []
        self.keep_in: list[tuple[Shape, Found]] = []
        self.paths: list[tuple[np.ndarray, Found]] = []
        self.waypoints: list[tuple[np.ndarray, Found]] = []  # POINTs on PATH_THROUGH, WCS (3,)
        self.solids: list[tuple[np.ndarray, np.ndarray, Found]] = []
        self.layers: Counter = Counter()
        self.open_elsewhere: list[Found] = []

    def walk(self, msp, tally: Tally, limits: LimitsSettings) -> None:
        meshed = 0  # solid mesh vertices on obstacle layers
        drawn = 0  # polyline vertices on obstacle layers: the vertex limit before the (slower) conversion
        keep_seen = False
        skipped = lambda found, reason: self._left_out(found, reason, tally)  # noqa: E731
        for count, found in enumerate(walk(msp, skipped, tally.expanded), 1):
            check(limits, "entities", count, str(tally.path), "the entities (block references expanded)")
            key = found.layer.casefold()
            self.layers[found.layer] += 1
            if key == self.path_key:
                self._path_piece(found, tally)
                continue
            keep = key == self.keep_key
            if key == THROUGH_LAYER.casefold() and not keep:
                self._waypoint(found, tally)
                continue
            if _is_open_curve(found):
                self.open_elsewhere.append(found)
            if keep:
                keep_seen, self.keep_in_name = True, found.layer
            elif not self.is_obstacle(found.layer):
                tally.outcome(found, "other layer")
                continue
            if is_solid(found.entity) and not keep:
                try:
                    V, F = mesh_arrays(found)
                except Skip as reason:
                    self._left_out(found, reason, tally)
                    continue
                meshed += len(V)
                check(limits, "vertices", meshed, str(tally.path), "the obstacle meshes' vertices")
                self.solids.append((V, F, found))
                continue
            if found.dxftype in ("LWPOLYLINE", "POLYLINE"):
                drawn += len(found.entity)
                check(limits, "vertices", drawn, str(tally.path), "the obstacle polylines' vertices")
            for shape in self._shapes(found, tally):
                (self.keep_in if keep else self.shapes).append((shape, found))
        if self.keep_key is not None and not keep_seen:
            raise InputError(
                f"{tally.path}: nothing drawn on the keep-in layer {self.keep_in_name}; the drawing's layers "
                f"(entities): {', '.join(f'{n} ({c})' for n, c in sorted(self.layers.items())) or 'none'}"
            )

    def _shapes(self, found: Found, tally: Tally) -> list[Shape]:
        """The converted shapes of an entity, or [] (skipped with the reason)."""
        import ezdxf

        try:
            shapes = convert(found)
            finite(np.concatenate([seg.hull() for shape in shapes for seg in shape.segments]))
        except Skip as reason:  # a Damage refuses
            self._left_out(found, reason, tally)
            return []
        except (ValueError, ArithmeticError, IndexError, TypeError, AttributeError, ezdxf.DXFError) as exc:
            self._left_out(found, Damage(f"unreadable ({one_line(exc)})"), tally)
            return []
        tally.outcome(found, "shape")
        return shapes

    def _left_out(self, found: Found, reason: Skip, tally: Tally) -> None:
        """Skip an entity; a damaged one (unreadable, a number written as nan, inf or 1e999)
        refuses the drawing unless damage is accepted: what it drew is unknown, and a curve could
        be certified through a part that was left out."""
        if isinstance(reason, Damage) and not self.accept_damaged and self._read(found.layer):
            raise InputError(
                f"{tally.path}: {found.label} on layer {found.layer}: {reason.reason}; what it draws is unknown, "
                f"so the drawing is refused (--accept-damaged leaves the entity out)"
            )
        tally.skip(found, reason)

    def _read(self, layer: str) -> bool:
        """Whether what is drawn on ``layer`` is read: an obstacle, keep-in, path or waypoint layer."""
        key = layer.casefold()
        return key in (self.path_key, self.keep_key, THROUGH_LAYER.casefold()) or bool(self.is_obstacle(layer))

    def _path_piece(self, found: Found, tally: Tally) -> None:
        try:
            self.paths.append((finite(path_vertices(found)), found))
        except Skip as reason:
            self._left_out(found, reason, tally)
        except (ValueError, ArithmeticError, IndexError, TypeError, AttributeError) as exc:
            self._left_out(found, Damage(f"unreadable ({one_line(exc)})"), tally)

    def _waypoint(self, found: Found, tally: Tally) -> None:
        try:
            self.waypoints.append((finite(waypoint_location(found)), found))
            tally.outcome(found, "waypoint")
        except Skip as reason:
            self._left_out(found, reason, tally)
        except (ValueError, ArithmeticError, IndexError, TypeError, AttributeError) as exc:
            self._left_out(found, Damage(f"unreadable ({one_line(exc)})"), tally)


def _is_open_curve(found: Found) -> bool:
    """Could the entity be a path: an open polyline, LINE, ARC or SPLINE?"""
    e, kind = found.entity, found.dxftype
    if kind not in PATH_TYPES:
        return False
    try:
        if kind == "LWPOLYLINE":
            return not e.closed
        if kind == "POLYLINE":
            return not e.is_closed and (e.is_2d_polyline or e.is_3d_polyline)
        return kind != "SPLINE" or not e.closed
    except Exception:  # noqa: BLE001 -- a damaged entity is no candidate
        return False
