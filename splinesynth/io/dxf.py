"""Read a drawing: obstacles (closed contours) and the path (an open polyline or LINE on the path
layer). This first reader takes closed LWPOLYLINEs as obstacles; the full importer extends it."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..geometry.obstacles import Obstacle

INSUNITS = {0: "unitless", 1: "in", 2: "ft", 3: "mi", 4: "mm", 5: "cm", 6: "m", 7: "km",
            8: "uin", 9: "mil", 10: "yd", 11: "A", 12: "nm", 13: "um", 14: "dm"}


@dataclass(frozen=True)
class Drawing:
    """What a drawing holds for us: obstacles, the path polyline (m, dim) or None, units."""

    obstacles: tuple[Obstacle, ...]
    path: np.ndarray | None
    units: str = "unitless"
    path_layer: str = "PATH"
    source: str = ""
    dxfversion: str = ""
    skipped: tuple[str, ...] = field(default=())


def open_document(path: str | Path):
    """ezdxf document of a DXF file; InputError naming the file when it cannot be read."""
    import ezdxf

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    try:
        return ezdxf.readfile(path)
    except (IOError, ezdxf.DXFError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{path}: not a readable DXF file ({exc})") from None


def read_drawing(path: str | Path, path_layer: str = "PATH") -> Drawing:
    """Obstacles from closed LWPOLYLINEs off the path layer; the path from an open LWPOLYLINE or
    LINE on it."""
    doc = open_document(path)
    msp = doc.modelspace()
    obstacles, paths = [], []
    for entity in msp.query("LWPOLYLINE LINE"):
        on_path = entity.dxf.layer.upper() == path_layer.upper()
        if entity.dxftype() == "LINE":
            if on_path:
                paths.append(np.array([entity.dxf.start[:2], entity.dxf.end[:2]], dtype=float))
            continue
        points = np.array([p[:2] for p in entity.get_points("xy")], dtype=float)
        if on_path and not entity.closed:
            paths.append(points)
        elif entity.closed and not on_path:
            obstacles.append(Obstacle.from_polygon(
                points, source=f"{path}: LWPOLYLINE #{entity.dxf.handle}", layer=entity.dxf.layer))
    if len(paths) > 1:
        raise InputError(f"{path}: {len(paths)} paths on layer {path_layer}, expected one")
    units = INSUNITS.get(int(doc.header.get("$INSUNITS", 0)), "unitless")
    return Drawing(tuple(obstacles), paths[0] if paths else None, units, path_layer, str(path), doc.dxfversion)
