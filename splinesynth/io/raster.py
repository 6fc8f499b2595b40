"""The previews' canvas: filled rings, strokes, markers and text on a Pillow image drawn at
SUPERSAMPLE times the picture's size and reduced by box averaging at the end (Pillow's polygons
and lines are not antialiased; averaging 2 x 2 samples gives edges 5 levels of coverage).

Coordinates are the picture's pixels (x right, y down, floats); widths and font sizes are in
pixels too. Translucent layers are drawn whole into a coverage mask first and blended once, so
overlapping rings or a polyline's joints are not blended twice. Text uses DejaVu Sans from
matplotlib's data folder (found without importing matplotlib), else Pillow's own font.

Importing this module imports Pillow (~20 ms), not matplotlib.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

SUPERSAMPLE = 2
WHITE = (255, 255, 255)
PIXEL_CENTRE = 0.5  # Pillow puts pixel k's centre at k; a picture coordinate puts it at k + 0.5
TILE = 128  # supersampled pixels: the side of the tiles a translucent layer is blended in
# points of a polyline drawn with round joints (a densely sampled curve's bends are too slight to show)
JOINTS_UP_TO = 200
Color = tuple[int, int, int]


def rgb(color: str) -> Color:
    """``#rrggbb`` as an RGB triple."""
    return int(color[1:3], 16), int(color[3:5], 16), int(color[5:7], 16)


def blend(color: Color, alpha: float, under: Color = WHITE) -> Color:
    """``color`` at ``alpha`` over ``under``, as one opaque colour."""
    return tuple(round(alpha * c + (1 - alpha) * u) for c, u in zip(color, under))  # type: ignore[return-value]


@lru_cache(maxsize=1)
def _font_path() -> str | None:
    spec = importlib.util.find_spec("matplotlib")
    for folder in spec.submodule_search_locations or [] if spec else []:
        path = Path(folder) / "mpl-data" / "fonts" / "ttf" / "DejaVuSans.ttf"
        if path.is_file():
            return str(path)
    return None


@lru_cache(maxsize=32)
def font(size: float) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """The text font at ``size`` supersampled pixels (DejaVu Sans, else Pillow's default)."""
    path = _font_path()
    return ImageFont.truetype(path, round(size)) if path else ImageFont.load_default(round(size))


def text_size(text: str, size: float) -> tuple[float, float]:
    """Width and height in picture pixels of ``text`` (lines joined by newlines) at ``size`` pixels."""
    mask = _text_mask(text, round(size * SUPERSAMPLE), 0)
    return mask.width / SUPERSAMPLE, mask.height / SUPERSAMPLE


@lru_cache(maxsize=4096)
def _text_mask(text: str, size: int, rotation: int) -> Image.Image:
    """``text`` rendered once per process as a coverage mask (its box from the origin: the first
    line's ascent included), ``rotation`` 0 or 90 degrees: tick values, legend entries and axis
    labels recur from one preview to the next."""
    face = font(size)
    spacing = round(0.2 * size)
    probe = ImageDraw.Draw(Image.new("L", (1, 1)))
    _, _, right, bottom = probe.multiline_textbbox((0, 0), text, font=face, spacing=spacing)
    mask = Image.new("L", (max(int(right), 1), max(int(bottom), 1)), 0)
    ImageDraw.Draw(mask).multiline_text((0, 0), text, fill=255, font=face, spacing=spacing)
    return mask.transpose(Image.Transpose.ROTATE_90) if rotation == 90 else mask


class Canvas:
    """A white picture of ``width`` x ``height`` pixels to draw on; :meth:`pixels` gives the result."""

    def __init__(self, width: int, height: int) -> None:
        self.image = Image.new("RGB", (width * SUPERSAMPLE, height * SUPERSAMPLE), WHITE)
        self.draw = ImageDraw.Draw(self.image)

    def pixels(self) -> np.ndarray:
        """The picture, (height, width, 3) uint8, read-only: the samples averaged."""
        reduced = self.image.reduce(SUPERSAMPLE)
        return np.frombuffer(reduced.tobytes(), dtype=np.uint8).reshape(reduced.height, reduced.width, 3)

    def ink(self, step: int, darker_than: int = 200) -> np.ndarray:
        """Which pixels, sampled every ``step`` picture pixels, are darker than ``darker_than``
        (luminance 0-255): (height // step, width // step) bool."""
        size = (self.image.width // (step * SUPERSAMPLE), self.image.height // (step * SUPERSAMPLE))
        return np.asarray(self.image.resize(size, Image.Resampling.NEAREST).convert("L")) < darker_than

    # -- shapes -------------------------------------------------------------------------------------

    def _box(self, points: Sequence[np.ndarray], pad: float) -> tuple[int, int, int, int] | None:
        """The supersampled pixel box around ``points`` (+ ``pad``), clipped to the canvas; None when empty."""
        if not points:
            return None
        allp = np.concatenate([np.asarray(p, dtype=float).reshape(-1, 2) for p in points])
        lo = np.floor(allp.min(axis=0) * SUPERSAMPLE - pad * SUPERSAMPLE) - 1
        hi = np.ceil(allp.max(axis=0) * SUPERSAMPLE + pad * SUPERSAMPLE) + 2
        x0, y0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
        x1, y1 = min(int(hi[0]), self.image.width), min(int(hi[1]), self.image.height)
        return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None

    def _paint(self, mask: Image.Image, box: tuple[int, int, int, int], color: Color, tiles: set | None = None) -> None:
        """Blend ``color`` through ``mask`` (coverage times alpha, drawn so: overlaps blend once)
        into ``box``, a tile at a time, each cut to what it covers (a paste through a mask costs
        per pixel of its box, and a thin curve across the picture covers few tiles); ``tiles``:
        the (column, row) of the only tiles that can hold ink, when known."""
        x0, y0 = box[:2]
        every = ((tx, ty) for ty in range(0, mask.height, TILE) for tx in range(0, mask.width, TILE))
        for tx, ty in every if tiles is None else sorted((c * TILE, r * TILE) for c, r in tiles):
            if tx >= mask.width or ty >= mask.height:
                continue
            tile = mask.crop((tx, ty, min(tx + TILE, mask.width), min(ty + TILE, mask.height)))
            inner = tile.getbbox()
            if inner is None:
                continue
            tile = tile.crop(inner)
            left, top = x0 + tx + inner[0], y0 + ty + inner[1]
            self.image.paste(color, (left, top, left + tile.width, top + tile.height), tile)

    def fill(self, shapes: Sequence[tuple[np.ndarray, Sequence[np.ndarray]]], color: Color, alpha: float = 1.0) -> None:
        """Fill the union of ``shapes``, each an outer ring and its holes ((m, 2) pixel arrays), in
        ``color`` at ``alpha`` (blended once where shapes overlap). Opaque shapes without holes
        are drawn straight onto the picture; the others through a coverage mask of their box."""
        shapes = [(outer, holes) for outer, holes in shapes if len(outer) >= 3]
        cover = _cover(alpha)
        origin = np.zeros(2)
        if alpha >= 1.0:
            for flat in _flats([outer for outer, holes in shapes if not holes], origin):
                self.draw.polygon(flat, fill=color)
            shapes = [(outer, holes) for outer, holes in shapes if holes]
        box = self._box([outer for outer, _ in shapes], 0.0)
        if box is None:
            return
        x0, y0 = box[0], box[1]
        mask, draw, offset = _mask(box)
        for outer, holes in shapes:
            if not holes:
                draw.polygon(_flat(outer, offset), fill=cover)
                continue
            own = self._box([outer], 0.0)
            if own is None:
                continue
            sub = Image.new("L", (own[2] - own[0], own[3] - own[1]), 0)
            sub_draw = ImageDraw.Draw(sub)
            own_offset = np.array(own[:2], dtype=float)
            sub_draw.polygon(_flat(outer, own_offset), fill=255)
            for hole in holes:
                if len(hole) >= 3:
                    sub_draw.polygon(_flat(hole, own_offset), fill=0)
            mask.paste(cover, (own[0] - x0, own[1] - y0, own[2] - x0, own[3] - y0), sub)
        self._paint(mask, box, color)

    def strokes(
        self,
        lines: Sequence[np.ndarray],
        color: Color,
        width: float,
        alpha: float = 1.0,
        closed: bool = False,
        dash: tuple[float, float] | None = None,
    ) -> None:
        """Stroke each polyline of ``lines`` ((m, 2) pixels) ``width`` pixels wide, with round joints;
        ``closed``: back to its first point; ``dash``: (on, off) lengths in pixels."""
        lines = [np.asarray(line, dtype=float) for line in lines if len(line) >= 2]
        if not lines:
            return
        close_flat = (
            closed and alpha >= 1.0 and dash is None
        )  # a sheet's thousands of rings: closed in their flat lists
        if closed and not close_flat:
            lines = [np.vstack([line, line[:1]]) for line in lines]
        if dash is not None:
            lines = [piece for line in lines for piece in _dashes(line, *dash)]
        px = max(1, round(width * SUPERSAMPLE))
        joint = "curve" if px > 2 and max(len(line) for line in lines) <= JOINTS_UP_TO else None
        if alpha >= 1.0:  # opaque: straight onto the picture (a joint drawn twice looks the same)
            for flat in _flats(lines, np.zeros(2)):
                self.draw.line(flat + flat[:2] if close_flat else flat, fill=color, width=px, joint=joint)
            return
        box = self._box(lines, width)
        if box is None:
            return
        mask, draw, offset = _mask(box)
        for line in lines:
            draw.line(_flat(line, offset), fill=_cover(alpha), width=px, joint=joint)
        self._paint(mask, box, color, _tiles(lines, width, offset))

    def markers(
        self,
        points: np.ndarray,
        shape: str,
        size: float,
        face: Color | None,
        edge: Color,
        edge_width: float,
    ) -> None:
        """A marker (``shape`` "o" circle or "s" square, ``size`` pixels across) at each point;
        ``face`` None: hollow."""
        half = size * SUPERSAMPLE / 2
        width = max(1, round(edge_width * SUPERSAMPLE))
        for x, y in np.asarray(points, dtype=float).reshape(-1, 2) * SUPERSAMPLE:
            box = (x - half, y - half, x + half, y + half)
            if shape == "o":
                self.draw.ellipse(box, fill=face, outline=edge, width=width)
            else:
                self.draw.rectangle(box, fill=face, outline=edge, width=width)

    def polygons(
        self, polygons: Sequence[np.ndarray], colors: np.ndarray, alpha: float, edge: Color | None, edge_width: float
    ) -> None:
        """Fill each polygon ((m, 2) pixels) in its own colour (``colors`` (n, 3)) at ``alpha``, one
        after the other (each blended over the ones before: the painter's order is the caller's),
        outlined in ``edge`` when given."""
        draw = ImageDraw.Draw(self.image, "RGBA")
        a = round(255 * alpha)
        width = max(1, round(edge_width * SUPERSAMPLE))
        outline = None if edge is None else (*edge, a)
        for flat, color in zip(_flats(polygons, np.zeros(2)), np.asarray(colors, dtype=int).tolist()):
            draw.polygon(flat, fill=(*color, a), outline=outline, width=width)

    def rectangle(
        self, box: tuple[float, float, float, float], fill: Color | None, edge: Color | None, width: float = 1.0
    ) -> None:
        """An axis-aligned rectangle (x0, y0, x1, y1 pixels), filled and/or outlined."""
        scaled = tuple(v * SUPERSAMPLE for v in box)
        self.draw.rectangle(scaled, fill=fill, outline=edge, width=max(1, round(width * SUPERSAMPLE)))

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
        over what is drawn, outlined ``width`` wide."""
        x0, y0, x1, y1 = (round(v * SUPERSAMPLE) for v in box)
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, self.image.width), min(y1, self.image.height)
        if x1 <= x0 or y1 <= y0:
            return
        radius = min(round(radius * SUPERSAMPLE), (x1 - x0) // 2, (y1 - y0) // 2)
        under = self.image.crop((x0, y0, x1, y1))
        self.image.paste(Image.blend(under, Image.new("RGB", under.size, fill), alpha), (x0, y0))
        if radius > 0:  # outside the rounded corners, what was there before (a paste through a mask costs per pixel)
            outside = Image.new("L", (2 * radius, 2 * radius), 255)
            ImageDraw.Draw(outside).ellipse((0, 0, 2 * radius - 1, 2 * radius - 1), fill=0)
            w, h = x1 - x0, y1 - y0
            for cx, cy in ((0, 0), (w - radius, 0), (0, h - radius), (w - radius, h - radius)):
                qx, qy = (0 if cx == 0 else radius), (0 if cy == 0 else radius)
                quarter = outside.crop((qx, qy, qx + radius, qy + radius))
                self.image.paste(under.crop((cx, cy, cx + radius, cy + radius)), (x0 + cx, y0 + cy), quarter)
        self.draw.rounded_rectangle(
            (x0, y0, x1 - 1, y1 - 1), radius=radius, outline=edge, width=max(1, round(width * SUPERSAMPLE))
        )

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
        mask = _text_mask(text, round(size * SUPERSAMPLE), rotation)
        fx = {"left": 0.0, "center": 0.5, "right": 1.0}[ha]
        fy = {"top": 0.0, "center": 0.5, "bottom": 1.0}[va]
        X, Y = round(x * SUPERSAMPLE - fx * mask.width), round(y * SUPERSAMPLE - fy * mask.height)
        self.image.paste(color, (X, Y, X + mask.width, Y + mask.height), mask)
        return X / SUPERSAMPLE, Y / SUPERSAMPLE, (X + mask.width) / SUPERSAMPLE, (Y + mask.height) / SUPERSAMPLE


def _tiles(lines: Sequence[np.ndarray], width: float, offset: np.ndarray) -> set | None:
    """The (column, row) of the TILE-sized tiles of a mask at ``offset`` that strokes of ``lines``
    ``width`` wide can touch: the tiles of each segment's padded box (at most 2 x 2, as long as
    every segment is shorter than a tile less the padding); None when one is longer (then every
    tile is looked at)."""
    pad = width * SUPERSAMPLE + 2
    out: set = set()
    for line in lines:
        points = np.asarray(line, dtype=float)[:, :2] * SUPERSAMPLE - offset
        if len(points) < 2:
            continue
        lo, hi = np.minimum(points[:-1], points[1:]) - pad, np.maximum(points[:-1], points[1:]) + pad
        if (hi - lo).max() > TILE:
            return None
        first, last = np.maximum(np.floor(lo / TILE), 0).astype(int), np.maximum(np.floor(hi / TILE), 0).astype(int)
        for column in (first[:, 0], last[:, 0]):
            for row in (first[:, 1], last[:, 1]):
                out.update(zip(column.tolist(), row.tolist()))
    return out


def _cover(alpha: float) -> int:
    """The mask value that blends at ``alpha``."""
    return max(0, min(255, round(255 * alpha)))


def _mask(box: tuple[int, int, int, int]) -> tuple[Image.Image, ImageDraw.ImageDraw, np.ndarray]:
    """An empty coverage mask of ``box`` (supersampled pixels), a pen on it, and its origin."""
    mask = Image.new("L", (box[2] - box[0], box[3] - box[1]), 0)
    return mask, ImageDraw.Draw(mask), np.array(box[:2], dtype=float)


def _flats(lines: Sequence[np.ndarray], offset: np.ndarray) -> list[list[float]]:
    """:func:`_flat` of each of ``lines``, converted in one go (a sheet has thousands of rings)."""
    if not lines:
        return []
    flat = _flat(np.concatenate([np.asarray(line, dtype=float)[:, :2] for line in lines]), offset)
    ends = 2 * np.cumsum([len(line) for line in lines])
    return [flat[a:b] for a, b in zip([0, *ends[:-1].tolist()], ends.tolist())]


def _flat(points: np.ndarray, offset: np.ndarray) -> list[float]:
    """Pixels (m, 2) as the flat supersampled list Pillow takes, relative to ``offset``."""
    return (np.asarray(points, dtype=float)[:, :2] * SUPERSAMPLE - offset - PIXEL_CENTRE).ravel().tolist()


def _dashes(line: np.ndarray, on: float, off: float) -> list[np.ndarray]:
    """The dashes of a polyline: pieces ``on`` long, ``off`` apart, along its length."""
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))])
    starts = np.arange(0.0, along[-1], on + off)
    ends = np.minimum(starts + on, along[-1])
    first = np.column_stack([np.interp(starts, along, line[:, k]) for k in range(2)])
    last = np.column_stack([np.interp(ends, along, line[:, k]) for k in range(2)])
    lo, hi = np.searchsorted(along, starts, side="right"), np.searchsorted(along, ends, side="left")
    return [np.vstack([first[i : i + 1], line[lo[i] : hi[i]], last[i : i + 1]]) for i in range(len(starts))]
