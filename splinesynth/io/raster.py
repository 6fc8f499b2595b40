"""The previews' canvas: filled rings, strokes, markers and text, antialiased by AGG (aggdraw)
at the picture's own size: exact coverage per pixel, nothing supersampled to be reduced.

Coordinates are the picture's pixels (x right, y down, floats; pixel k spans [k, k + 1]); widths
and font sizes are in pixels too. A translucent call's rings or lines are one path filled under
the nonzero rule, every ring turned the same way (holes against their outer ring), so overlaps
and a polyline's joints are blended once; opaque ones are drawn a shape or ring at a time (AGG
fills many small paths faster than one large one). Text is drawn by aggdraw's FreeType in DejaVu
Sans (from matplotlib's data folder, found without importing matplotlib) at whole pixel sizes,
laid out as Pillow measures it (boxes kept per process: tick values and legend entries recur).

Importing this module imports Pillow and aggdraw (~20 ms), not matplotlib.
"""

from __future__ import annotations

import ctypes
import importlib.util
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

import aggdraw
import numpy as np
from PIL import Image, ImageDraw, ImageFont

WHITE = (255, 255, 255)
# aggdraw fills a path grown by a quarter pixel (with a pen, by a quarter of its width, under it):
# fill() gives it rings shrunk as much
GROWTH = 0.25
MARKER_SIDES = 24  # a round marker's polygon (a few pixels across: its area within 1 %)
CORNER_SIDES = 8  # each rounded corner of a legend's frame
# pixels: AGG keeps coordinates in 24.8 fixed point (|x| < 8.4e6) and draws nothing right beyond;
# shapes reaching further (a keep-in frame far outside what is zoomed on) are clipped to this square
SAFE = 1.0e6
Color = tuple[int, int, int]
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # glibc's mallopt parameters (malloc.h)


def keep_freed_memory() -> None:
    """Have glibc's malloc keep freed memory (up to 256 MB) for the process instead of giving it
    back at once, and serve blocks up to 32 MB from it: a picture's 3.3 MB buffers, made and freed
    several times per preview, otherwise come back as fresh pages, and their page faults cost more
    than the drawing (two reads of a picture and a copy: ~9.7 ms against 0.7 ms on the benchmark
    machine). For a process's entry point; does nothing without glibc."""
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(M_MMAP_THRESHOLD, 32 << 20)
        libc.mallopt(M_TRIM_THRESHOLD, 256 << 20)
    except (OSError, AttributeError):
        pass


def rgb(color: str) -> Color:
    """``#rrggbb`` as an RGB triple."""
    return int(color[1:3], 16), int(color[3:5], 16), int(color[5:7], 16)


def blend(color: Color, alpha: float, under: Color = WHITE) -> Color:
    """``color`` at ``alpha`` over ``under``, as one opaque colour."""
    return tuple(round(alpha * c + (1 - alpha) * u) for c, u in zip(color, under))  # type: ignore[return-value]


@lru_cache(maxsize=1)
def _font_path() -> str:
    """DejaVu Sans from matplotlib's data folder (matplotlib is a dependency; not imported)."""
    spec = importlib.util.find_spec("matplotlib")
    for folder in spec.submodule_search_locations or [] if spec else []:
        path = Path(folder) / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"
        if path.is_file():
            return str(path)
    raise FileNotFoundError("DejaVuSans.ttf not found in matplotlib's data folder (reinstall matplotlib)")


@lru_cache(maxsize=32)
def font(size: float) -> ImageFont.FreeTypeFont:
    """The text font at ``size`` pixels, as Pillow measures it."""
    return ImageFont.truetype(_font_path(), size)


def text_size(text: str, size: float) -> tuple[float, float]:
    """Width and height in pixels of ``text`` (lines joined by newlines) at ``size`` pixels."""
    width, height, _ = _text_box(text, _font_size(size))
    return float(width), float(height)


def _font_size(size: float) -> int:
    """A font size in whole pixels: aggdraw renders a fractional size at its integer part, and
    Pillow measures the text at the size drawn."""
    return max(round(size), 1)


@lru_cache(maxsize=4096)
def _text_box(text: str, size: int) -> tuple[int, int, tuple[int, ...]]:
    """The box of ``text`` at ``size`` pixels (width: the widest line as aggdraw advances or
    Pillow inks it; height: from the origin, the first line's ascent included, as Pillow lays it
    out) and where each line starts below the first. Kept per process: tick values, legend
    entries and axis labels recur from one preview to the next."""
    face = font(size)
    lines = text.split("\n")
    if len(lines) == 1:  # what multiline_textbbox gives for one line, without its layout of lines
        _, _, right, bottom = face.getbbox(text)
    else:
        _, _, right, bottom = _pillow_probe().multiline_textbbox((0, 0), text, font=face, spacing=_spacing(size))
    advance = max(_probe().textsize(line, _agg_font(WHITE, size))[0] for line in lines)
    line = _line_step(size)
    rows = tuple(k * round(line) for k in range(len(lines)))
    return max(int(np.ceil(max(right, advance))), 1), max(int(np.ceil(bottom)), 1), rows


def _spacing(size: int) -> int:
    """Pillow's spacing between lines of text at ``size`` pixels, as this module asks for it."""
    return round(0.2 * size)


@lru_cache(maxsize=64)
def _line_step(size: int) -> float:
    """From one line of text to the next at ``size`` pixels, as Pillow lays lines out."""
    return _pillow_probe().textbbox((0, 0), "A", font=font(size))[3] + _spacing(size)


@lru_cache(maxsize=1)
def _pillow_probe() -> ImageDraw.ImageDraw:
    """A one-pixel Pillow drawing to measure text on."""
    return ImageDraw.Draw(Image.new("L", (1, 1)))


@lru_cache(maxsize=1)
def _probe() -> aggdraw.Draw:
    """A one-pixel drawing to measure text on."""
    return aggdraw.Draw("RGB", (1, 1))


@lru_cache(maxsize=64)
def _agg_font(color: Color, size: int) -> aggdraw.Font:
    """The text font as aggdraw draws it, in ``color`` at ``size`` pixels."""
    return aggdraw.Font(color, _font_path(), size)


class Canvas:
    """A white picture of ``width`` x ``height`` pixels to draw on; :meth:`pixels` gives the result."""

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        self.draw = aggdraw.Draw("RGB", (width, height))  # white

    def pixels(self) -> np.ndarray:
        """The picture, (height, width, 3) uint8, read-only."""
        return np.frombuffer(self.draw.tobytes(), dtype=np.uint8).reshape(self.height, self.width, 3)

    def ink(self, step: int, darker_than: int = 200) -> np.ndarray:
        """Which pixels, sampled every ``step`` pixels, are darker than ``darker_than``
        (luminance 0-255, Pillow's weights): (height // step, width // step) bool."""
        rows, columns = self.height // step, self.width // step
        sample = self.pixels()[step // 2 : rows * step : step, step // 2 : columns * step : step].astype(np.uint32)
        luminance = (sample[..., 0] * 19595 + sample[..., 1] * 38470 + sample[..., 2] * 7471 + 0x8000) >> 16
        return luminance < darker_than

    # -- shapes -------------------------------------------------------------------------------------

    def fill(self, shapes: Sequence[tuple[np.ndarray, Sequence[np.ndarray]]], color: Color, alpha: float = 1.0) -> None:
        """Fill the union of ``shapes``, each an outer ring and its holes ((m, 2) pixel arrays), in
        ``color`` at ``alpha`` (blended once where shapes overlap). Opaque shapes are filled one by
        one: where two only touch along an edge, a hairline of what lies under shows there (the
        previews outline every obstacle, which covers it)."""
        shapes = [(outer, [h for h in inner if len(h) >= 3]) for outer, inner in shapes if len(outer) >= 3]
        if not shapes:
            return
        brush = aggdraw.Brush(color, _opacity(alpha))
        if alpha >= 1.0:  # opaque: a shape at a time (AGG fills small paths faster than one large one)
            plain = [outer for outer, inner in shapes if not inner]
            if plain:
                for flat in _ring_flats(plain, [False] * len(plain), GROWTH):
                    if flat:
                        self.draw.polygon(flat, None, brush)
            shapes = [(outer, inner) for outer, inner in shapes if inner]
            for outer, inner in shapes:
                self.draw.path(_closed_path([outer, *inner], [False] + [True] * len(inner), GROWTH), None, brush)
            return
        rings = [ring for outer, inner in shapes for ring in (outer, *inner)]
        holes = [hole for _, inner in shapes for hole in (False, *[True] * len(inner))]
        self.draw.path(_closed_path(rings, holes, GROWTH), None, brush)

    def strokes(
        self,
        lines: Sequence[np.ndarray],
        color: Color,
        width: float,
        alpha: float = 1.0,
        closed: bool = False,
        dash: tuple[float, float] | None = None,
    ) -> None:
        """Stroke each polyline of ``lines`` ((m, 2) pixels) ``width`` pixels wide, with mitred
        joints and butt ends; ``closed``: back to its first point; ``dash``: (on, off) lengths in pixels."""
        lines = [np.asarray(line, dtype=float)[:, :2] for line in lines if len(line) >= 2]
        if not lines:
            return
        if dash is not None and closed:
            lines, closed = [np.vstack([line, line[:1]]) for line in lines], False
        if not closed and np.abs(np.concatenate(lines)).max() > SAFE:
            lines = [piece for line in lines for piece in _safe_pieces(line)]
        if dash is not None:
            lines = [piece for line in lines for piece in _dashes(line, *dash)]
        pen = aggdraw.Pen(color, width, _opacity(alpha))
        if closed and alpha >= 1.0:  # a ring at a time (faster than one path), overlaps drawn over
            for flat in _flats(lines):
                if flat:
                    self.draw.polygon(flat, pen)
        elif closed:
            self.draw.path(_closed_path(lines, [False] * len(lines)), pen, None)
        elif not lines:
            return
        elif len(lines) == 1:
            self.draw.line(lines[0].ravel().tolist(), pen)
        else:  # one path: a call for all (dashes, grid lines), and translucent lines blend once
            path = aggdraw.Path()
            for line in lines:
                (x0, y0), *rest = line.tolist()
                path.moveto(x0, y0)
                for x, y in rest:
                    path.lineto(x, y)
            self.draw.path(path, pen, None)

    def markers(
        self,
        points: np.ndarray,
        shape: str,
        size: float,
        face: Color | None,
        edge: Color,
        edge_width: float,
    ) -> None:
        """A marker (``shape`` "o" circle or "s" square, ``size`` pixels across, its edge inside
        that size) at each point; ``face`` None: hollow."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        points = points[np.all(np.abs(points) <= SAFE, axis=1)]  # the others are far off the picture
        if not len(points):
            return
        half = size / 2 - edge_width / 2  # the edge's centre line
        if shape == "o":
            angles = np.linspace(0.0, 2 * np.pi, MARKER_SIDES, endpoint=False)
            outline = half * np.column_stack([np.cos(angles), np.sin(angles)])
        else:
            outline = half * np.array([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)])
        path = aggdraw.Path()
        for ring in (points[:, None, :] + outline[None]).reshape(len(points), -1).tolist():
            path.polygon(ring)  # all turned alike: overlapping markers add up
        brush = None if face is None else aggdraw.Brush(face)
        self.draw.path(path, aggdraw.Pen(edge, edge_width), brush)

    def polygons(
        self, polygons: Sequence[np.ndarray], colors: np.ndarray, alpha: float, edge: Color | None, edge_width: float
    ) -> None:
        """Fill each polygon ((m, 2) pixels) in its own colour (``colors`` (n, 3)) at ``alpha``, one
        after the other (each blended over the ones before: the painter's order is the caller's),
        outlined in ``edge`` when given."""
        if not len(polygons):
            return
        opacity = _opacity(alpha)
        pen = None if edge is None else aggdraw.Pen(edge, edge_width, opacity)
        # translucent and unedged: shrunk for aggdraw to grow back, so that neighbours do not overlap
        # (blended twice: a dark seam); opaque ones keep the growth, which closes the seams
        shrunk = pen is None and alpha < 1.0
        flats = _ring_flats(polygons, [False] * len(polygons), GROWTH) if shrunk else _flats(polygons)
        brushes: dict[tuple[int, ...], aggdraw.Brush] = {}
        for flat, color in zip(flats, np.asarray(colors, dtype=int).tolist()):
            if not flat:
                continue
            key = tuple(color)
            brush = brushes.get(key)
            if brush is None:
                brush = brushes[key] = aggdraw.Brush(key, opacity)
            self.draw.polygon(flat, pen, brush)

    def panel(
        self,
        box: tuple[float, float, float, float],
        fill: Color,
        alpha: float,
        edge: Color,
        width: float,
        radius: float,
    ) -> None:
        """A box with corners rounded by ``radius`` pixels (a legend's frame), filled at ``alpha``
        over what is drawn, outlined ``width`` wide inside the box."""
        x0, y0, x1, y1 = (float(v) for v in box)
        inset = width / 2
        x0, y0, x1, y1 = x0 + inset, y0 + inset, x1 - inset, y1 - inset
        if x1 <= x0 or y1 <= y0:
            return
        r = max(min(radius - inset, (x1 - x0) / 2, (y1 - y0) / 2), 0.0)
        quarter = np.linspace(0.0, np.pi / 2, CORNER_SIDES + 1)
        corners = [
            (x1 - r, y1 - r, 0.0),
            (x0 + r, y1 - r, np.pi / 2),
            (x0 + r, y0 + r, np.pi),
            (x1 - r, y0 + r, 1.5 * np.pi),
        ]
        ring = np.concatenate(
            [
                np.column_stack([cx + r * np.cos(start + quarter), cy + r * np.sin(start + quarter)])
                for cx, cy, start in corners
            ]
        )
        self.draw.polygon(ring.ravel().tolist(), aggdraw.Pen(edge, width), aggdraw.Brush(fill, _opacity(alpha)))

    # -- text -------------------------------------------------------------------------------------------

    def text(
        self,
        x: float,
        y: float,
        text: str,
        size: float,
        color: Color,
        ha: str = "left",
        va: str = "top",
        rotation: int = 0,
    ) -> tuple[float, float, float, float]:
        """Draw ``text`` (``size`` pixels; lines joined by newlines) aligned at (x, y): ``ha``
        left/center/right, ``va`` top/center/bottom of its box; ``rotation`` 0 or 90 (reading
        upwards). Returns the box it covers (x0, y0, x1, y1 pixels)."""
        size = _font_size(size)
        width, height, rows = _text_box(text, size)
        fx = {"left": 0.0, "center": 0.5, "right": 1.0}[ha]
        fy = {"top": 0.0, "center": 0.5, "bottom": 1.0}[va]
        face, lines = _agg_font(color, size), text.split("\n")
        if rotation == 90:  # drawn upright at the origin, turned a quarter left into its box
            left, top = round(x - fx * height), round(y - fy * width)
            self.draw.settransform((0.0, 1.0, float(left), -1.0, 0.0, float(top + width)))
            for line, row in zip(lines, rows):
                self.draw.text((0.0, float(row)), line, face)
            self.draw.settransform()
            return float(left), float(top), float(left + height), float(top + width)
        left, top = round(x - fx * width), round(y - fy * height)
        for line, row in zip(lines, rows):
            self.draw.text((float(left), float(top + row)), line, face)
        return float(left), float(top), float(left + width), float(top + height)


def _safe_ring(ring: np.ndarray) -> np.ndarray:
    """A closed ring ((m, 2) pixels) clipped to the square of half side SAFE (Sutherland-Hodgman:
    inside it, the same winding); the ring itself when it stays inside, as every ring but a far
    frame's does."""
    points = np.asarray(ring, dtype=float)[:, :2]
    if not len(points) or np.abs(points).max() <= SAFE:
        return points
    for axis in (0, 1):
        for side in (SAFE, -SAFE):
            if not len(points):
                return points
            inside = points[:, axis] * np.sign(side) <= SAFE
            kept: list[np.ndarray] = []
            for k in range(len(points)):
                p, q = points[k], points[(k + 1) % len(points)]
                if inside[k]:
                    kept.append(p)
                if inside[k] != inside[(k + 1) % len(points)]:
                    kept.append(p + (side - p[axis]) / (q[axis] - p[axis]) * (q - p))
            points = np.array(kept).reshape(-1, 2)
    return points


def _safe_pieces(line: np.ndarray) -> list[np.ndarray]:
    """An open polyline ((m, 2) pixels) clipped to the square of half side SAFE: the pieces of it
    inside (Liang-Barsky per segment); the line itself when it stays inside."""
    if np.abs(line).max() <= SAFE:
        return [line]
    pieces: list[list[np.ndarray]] = []
    last_end: np.ndarray | None = None
    for p, q in zip(line[:-1], line[1:]):
        lo, hi, d = 0.0, 1.0, q - p
        for axis in (0, 1):
            for bound, sign in ((SAFE, 1.0), (-SAFE, -1.0)):
                reach, start = sign * d[axis], sign * (bound - p[axis])
                if reach == 0.0:
                    if start < 0.0:
                        lo, hi = 1.0, 0.0
                elif reach > 0.0:
                    hi = min(hi, start / reach)
                else:
                    lo = max(lo, start / reach)
        if lo > hi:
            last_end = None
            continue
        a, b = p + lo * d, p + hi * d
        if last_end is None or lo > 0.0:
            pieces.append([a])
        pieces[-1].append(b)
        last_end = b if hi >= 1.0 else None
    return [np.array(piece) for piece in pieces if len(piece) >= 2]


def _opacity(alpha: float) -> int:
    """AGG's opacity (0-255) for ``alpha``."""
    return max(0, min(255, round(255 * alpha)))


def _closed_path(rings: Sequence[np.ndarray], holes: Sequence[bool], inset: float = 0.0) -> aggdraw.Path:
    """One path of closed ``rings`` (:func:`_ring_flats`): under the nonzero rule their union less
    the holes, and the strokes of crossing rings add up instead of cancelling."""
    path = aggdraw.Path()
    for flat in _ring_flats(rings, holes, inset):
        if flat:
            path.polygon(flat)
    return path


def _ring_flats(rings: Sequence[np.ndarray], holes: Sequence[bool], inset: float = 0.0) -> list[list[float]]:
    """Closed ``rings`` ((m, 2) pixels) as flat lists, each turned counter-clockwise on the screen,
    or clockwise where ``holes`` says so, and each shrunk by ``inset`` pixels (its vertices moved in
    along their mitres, at most 4 insets: aggdraw grows every ring it fills that much); a ring
    reaching beyond SAFE is clipped first, and one left with no area is an empty list."""
    points = np.concatenate([np.asarray(ring, dtype=float)[:, :2] for ring in rings])
    if np.abs(points).max() > SAFE:
        rings = [_safe_ring(ring) for ring in rings]
        kept = [k for k, ring in enumerate(rings) if len(ring) >= 3]
        out: list[list[float]] = [[] for _ in rings]
        if kept:
            flats = _ring_flats([rings[k] for k in kept], [holes[k] for k in kept], inset)
            for k, flat in zip(kept, flats):
                out[k] = flat
        return out
    counts = np.array([len(ring) for ring in rings])
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    ring = np.repeat(np.arange(len(rings)), counts)
    following = np.arange(len(points)) + 1
    following[starts + counts - 1] = starts  # each ring's last point is followed by its first
    cross = points[:, 0] * points[following, 1] - points[following, 0] * points[:, 1]
    area = np.add.reduceat(cross, starts)  # twice the signed area, y down: negative is counter-clockwise
    if inset:
        edge = points[following] - points
        length = np.hypot(edge[:, 0], edge[:, 1])
        inward = (
            np.column_stack([-edge[:, 1], edge[:, 0]])
            * (np.sign(area)[ring] / np.where(length > 0, length, 1.0))[:, None]
        )
        before = np.empty_like(inward)
        before[following] = inward  # the normal of the edge that ends at each point
        mitre = (before + inward) / np.maximum(1.0 + np.einsum("ij,ij->i", before, inward), 1e-12)[:, None]
        reach = np.hypot(mitre[:, 0], mitre[:, 1])
        points = points + inset * mitre * np.minimum(1.0, 4.0 / np.maximum(reach, 1e-12))[:, None]
    flip = ((area > 0) != np.asarray(holes, dtype=bool))[ring]
    index = np.arange(len(points))
    index = np.where(flip, 2 * starts[ring] + counts[ring] - 1 - index, index)
    return _split(points[index], counts)


def _flats(rings: Sequence[np.ndarray]) -> list[list[float]]:
    """Each of the closed ``rings`` ((m, 2) pixels) as the flat list AGG takes, converted in one go
    (a sheet has thousands of rings); clipped first where one reaches beyond SAFE (an empty list
    when nothing is left)."""
    if not rings:
        return []
    points = np.concatenate([np.asarray(ring, dtype=float)[:, :2] for ring in rings])
    if np.abs(points).max() > SAFE:
        clipped = [_safe_ring(ring) for ring in rings]
        return [ring.ravel().tolist() if len(ring) >= 3 else [] for ring in clipped]
    return _split(points, [len(ring) for ring in rings])


def _split(points: np.ndarray, counts: Sequence[int] | np.ndarray) -> list[list[float]]:
    """Points (n, 2) of consecutive rings of ``counts`` points as one flat list per ring (one
    conversion to Python floats for all)."""
    flat = points.ravel().tolist()
    ends = 2 * np.cumsum(counts)
    return [flat[a:b] for a, b in zip([0, *ends[:-1].tolist()], ends.tolist())]


def _dashes(line: np.ndarray, on: float, off: float) -> list[np.ndarray]:
    """The dashes of a polyline: pieces ``on`` long, ``off`` apart, along its length."""
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))])
    starts = np.arange(0.0, along[-1], on + off)
    ends = np.minimum(starts + on, along[-1])
    first = np.column_stack([np.interp(starts, along, line[:, k]) for k in range(2)])
    last = np.column_stack([np.interp(ends, along, line[:, k]) for k in range(2)])
    lo, hi = np.searchsorted(along, starts, side="right"), np.searchsorted(along, ends, side="left")
    pieces = np.stack([first, last], axis=1)  # most dashes hold no vertex of the line: two points
    return [
        pieces[i] if lo[i] >= hi[i] else np.vstack([first[i : i + 1], line[lo[i] : hi[i]], last[i : i + 1]])
        for i in range(len(starts))
    ]
