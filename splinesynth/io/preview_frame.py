"""The previews' plot furniture on a :class:`~splinesynth.io.raster.Canvas`: a plot box with equal
scale on both axes (its limits, the data-to-pixel map, ticks at 1, 2, 2.5 or 5 times a power of
ten, grid, frame, tick labels, axis labels, title) and legends (a line or swatch and a label per
entry, in a translucent rounded frame, put where it covers the fewest drawn points).

Sizes follow matplotlib's defaults (10 pt text, 8 pt legends, 3.5 pt ticks, 5 % margins), so
the previews read as the plots engineers are used to; the layout is computed here, in a few
dozen arithmetic steps, instead of by a plotting library's layout engine.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from splinesynth.io.raster import Canvas, Color, blend, rgb, text_size

DPI = 150
SIZE = (9.0, 5.5)  # inches
PIXELS = (round(SIZE[0] * DPI), round(SIZE[1] * DPI))  # (width, height)
MARGINS = {"left": 0.075, "right": 0.985, "bottom": 0.085, "top": 0.945}  # of the plot box, in picture fractions
MARGIN = 0.05  # of the data's range, on every side
MAX_TICKS = 9  # intervals per axis at most
BLACK: Color = (0, 0, 0)
GRID = blend(rgb("#b0b0b0"), 0.5)
LEGEND_EDGE = rgb("#cccccc")
LEGEND_ALPHA = 0.85


def nice_step(span: float, count: int) -> float:
    """A tick step of 1, 2, 2.5 or 5 times a power of ten giving about ``count`` intervals over ``span``."""
    raw = span / max(count, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    for factor in (1.0, 2.0, 2.5, 5.0, 10.0):
        if factor * power >= raw * (1 - 1e-9):
            return factor * power
    return 10.0 * power


def pt(points: float) -> float:
    """A length in typographic points in the picture's pixels."""
    return points * DPI / 72.0


@dataclass
class PlotBox:
    """The plot box of a picture and the data limits it shows (x0, x1, y0, y1), equal scale on both axes."""

    limits: tuple[float, float, float, float]
    box: tuple[float, float, float, float] = (  # x0, y0, x1, y1 in pixels (y down)
        MARGINS["left"] * PIXELS[0],
        (1 - MARGINS["top"]) * PIXELS[1],
        MARGINS["right"] * PIXELS[0],
        (1 - MARGINS["bottom"]) * PIXELS[1],
    )

    @classmethod
    def around(cls, lo: np.ndarray, hi: np.ndarray, margin: float = MARGIN) -> PlotBox:
        """Limits around the data box [lo, hi] with ``margin`` of its range on every side,
        widened on one axis to the plot box's shape (equal scale)."""
        frame = cls((0.0, 1.0, 0.0, 1.0))
        x0, y0, x1, y1 = frame.box
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        span = np.maximum(hi - lo, 0.0)
        if not np.all(span > 0):
            span = np.where(span > 0, span, max(float(span.max()), 1.0))
            lo, hi = (lo + hi) / 2 - span / 2, (lo + hi) / 2 + span / 2
        lo, hi = lo - margin * span, hi + margin * span
        centre, half = (lo + hi) / 2, (hi - lo) / 2
        aspect = (y1 - y0) / (x1 - x0)
        if half[1] < half[0] * aspect:
            half[1] = half[0] * aspect
        else:
            half[0] = half[1] / aspect
        frame.limits = (centre[0] - half[0], centre[0] + half[0], centre[1] - half[1], centre[1] + half[1])
        return frame

    def to_pixels(self, points: np.ndarray) -> np.ndarray:
        """Data points (m, 2+) as picture pixels (m, 2)."""
        points = np.asarray(points, dtype=float).reshape(-1, np.shape(points)[-1])
        (lx0, lx1, ly0, ly1), (x0, y0, x1, y1) = self.limits, self.box
        return np.column_stack(
            [x0 + (points[:, 0] - lx0) * (x1 - x0) / (lx1 - lx0), y1 - (points[:, 1] - ly0) * (y1 - y0) / (ly1 - ly0)]
        )

    def rings_to_pixels(self, rings: Sequence[np.ndarray]) -> list[np.ndarray]:
        """:meth:`to_pixels` of each of ``rings``, in one transform."""
        if not rings:
            return []
        pixels = self.to_pixels(np.concatenate([np.asarray(r, dtype=float)[:, :2] for r in rings]))
        return np.split(pixels, np.cumsum([len(r) for r in rings])[:-1])

    def ticks(self) -> tuple[np.ndarray, np.ndarray]:
        """The tick values on x and on y (one step for both: the scale is equal)."""
        lx0, lx1, ly0, ly1 = self.limits
        step = max(nice_step(lx1 - lx0, MAX_TICKS), nice_step(ly1 - ly0, MAX_TICKS))
        return tuple(  # type: ignore[return-value]
            step * np.arange(math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9) + 1)
            for lo, hi in ((lx0, lx1), (ly0, ly1))
        )

    def tick_pixels(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The tick values on x and on y and where they are: their pixel columns and rows."""
        xs, ys = self.ticks()
        px = self.to_pixels(np.column_stack([xs, np.full(len(xs), self.limits[2])]))[:, 0]
        py = self.to_pixels(np.column_stack([np.full(len(ys), self.limits[0]), ys]))[:, 1]
        return xs, ys, px, py

    def draw_grid(self, canvas: Canvas) -> None:
        """Light grid lines at the ticks (under the curves, over the obstacles)."""
        _, _, px, py = self.tick_pixels()
        x0, y0, x1, y1 = self.box
        lines = [np.array([[x, y0], [x, y1]]) for x in px] + [np.array([[x0, y], [x1, y]]) for y in py]
        canvas.strokes(lines, GRID, pt(0.3))

    def draw_frame(self, canvas: Canvas, xlabel: str, ylabel: str, title: str) -> None:
        """Blank what was drawn outside the box, then the frame, ticks, their labels, the axis labels, the title."""
        x0, y0, x1, y1 = self.box
        w, h = PIXELS
        white = (255, 255, 255)
        outside = np.array([(-1.0, -1.0), (w + 1.0, -1.0), (w + 1.0, h + 1.0), (-1.0, h + 1.0)])
        inside = np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], dtype=float)
        canvas.fill([(outside, [inside])], white)  # one shape: no seam where blanks would meet
        canvas.strokes([inside], BLACK, pt(0.8), closed=True)
        xs, ys, px, py = self.tick_pixels()
        digits = _decimals(float(xs[1] - xs[0]) if len(xs) > 1 else (float(ys[1] - ys[0]) if len(ys) > 1 else 1.0))
        tick, pad, size = pt(3.5), pt(3.5), pt(10)
        canvas.strokes([np.array([[x, y1], [x, y1 + tick]]) for x in px], BLACK, pt(0.8))
        canvas.strokes([np.array([[x0, y], [x0 - tick, y]]) for y in py], BLACK, pt(0.8))
        bottom, left = y1 + tick + pad, x0 - tick - pad
        for x, value in zip(px, xs):
            bottom = max(bottom, canvas.text(x, y1 + tick + pad, _label(value, digits), size, BLACK, "center")[3])
        for y, value in zip(py, ys):
            left = min(left, canvas.text(x0 - tick - pad, y, _label(value, digits), size, BLACK, "right", "center")[0])
        if xlabel:
            canvas.text((x0 + x1) / 2, bottom + pt(4), xlabel, size, BLACK, "center")
        if ylabel:
            canvas.text(left - pt(4), (y0 + y1) / 2, ylabel, size, BLACK, "right", "center", rotation=90)
        if title:
            canvas.text((x0 + x1) / 2, y0 - pt(6), title, size, BLACK, "center", "bottom")


def _decimals(step: float) -> int:
    """The fewest decimals that write every multiple of ``step`` exactly."""
    for digits in range(0, 12):
        if abs(round(step, digits) - step) <= 1e-9 * abs(step):
            return digits
    return 12


def _label(value: float, digits: int) -> str:
    text = f"{value:.{digits}f}"
    if float(text) == 0.0:
        text = text.lstrip("-")  # no negative zero
    return text.replace("-", "\u2212")  # the minus sign, as plots print it


@dataclass
class Entry:
    """A legend entry: its label and how its handle is drawn (a line, maybe dashed, maybe with a
    marker; or a swatch with a face and an edge)."""

    label: str
    color: Color = BLACK
    width: float = 0.0  # line width in pixels (0: a swatch)
    alpha: float = 1.0
    dash: tuple[float, float] | None = None
    marker: str | None = None
    marker_size: float = 0.0
    marker_face: Color | None = None
    face: Color | None = None  # a swatch
    face_alpha: float = 1.0
    edge: Color | None = None


@dataclass
class Legend:
    """Entries in a framed box; :meth:`size` before :meth:`draw` at a corner."""

    entries: list[Entry]
    font: float = pt(8)
    title: str = ""
    title_font: float = pt(8)
    box: tuple[float, float, float, float] = field(default=(0.0, 0.0, 0.0, 0.0))

    def row(self) -> float:
        """An entry's height: a line of text, or the handle's when taller."""
        return max(text_size("Ag", self.font)[1], 0.7 * self.font)

    def size(self) -> tuple[float, float]:
        f, row = self.font, self.row()
        width = max((text_size(e.label, f)[0] for e in self.entries), default=0.0) + 2.0 * f + 0.8 * f
        height = len(self.entries) * row + max(len(self.entries) - 1, 0) * 0.5 * f
        if self.title:
            tw, th = text_size(self.title, self.title_font)
            width, height = max(width, tw), height + th + 0.5 * f
        return width + 2 * 0.4 * f + 2 * pt(0.8), height + 2 * 0.4 * f + 2 * pt(0.8)

    def place(self, x: float, y: float) -> None:
        w, h = self.size()
        self.box = (x, y, x + w, y + h)

    def draw(self, canvas: Canvas) -> None:
        x0, y0, x1, y1 = self.box
        f = self.font
        canvas.panel(self.box, (255, 255, 255), LEGEND_ALPHA, LEGEND_EDGE, pt(0.8), 0.2 * f)
        y = y0 + 0.4 * f + pt(0.8)
        if self.title:
            y = canvas.text((x0 + x1) / 2, y, self.title, self.title_font, BLACK, "center")[3] + 0.5 * f
        row = self.row()
        left = x0 + 0.4 * f + pt(0.8)
        for entry in self.entries:
            middle = y + row / 2
            handle = (left, middle - 0.35 * f, left + 2.0 * f, middle + 0.35 * f)
            if entry.width > 0:
                line = np.array([[handle[0], middle], [handle[2], middle]])
                canvas.strokes([line], entry.color, entry.width, entry.alpha, dash=entry.dash)
            if entry.marker:
                mark = np.array([[(handle[0] + handle[2]) / 2, middle]])
                canvas.markers(mark, entry.marker, entry.marker_size, entry.marker_face, entry.color, pt(1.0))
            if entry.width <= 0 and not entry.marker:
                ring = np.array([handle[:2], (handle[2], handle[1]), handle[2:], (handle[0], handle[3])])
                if entry.face is not None:
                    canvas.fill([(ring, [])], entry.face, entry.face_alpha)
                if entry.edge is not None:
                    canvas.strokes([ring], entry.edge, pt(1.0), closed=True)
            canvas.text(left + 2.8 * f, middle, entry.label, f, BLACK, "left", "center")
            y += row + 0.5 * f


# where a legend may go: (vertical, horizontal), in matplotlib's order of preference for "best"
PLACES = {
    "upper right": ("upper", "right"),
    "upper left": ("upper", "left"),
    "lower left": ("lower", "left"),
    "lower right": ("lower", "right"),
    "right": ("center", "right"),
    "center left": ("center", "left"),
    "center right": ("center", "right"),
    "lower center": ("lower", "center"),
    "upper center": ("upper", "center"),
    "center": ("center", "center"),
}


def corner(box: tuple[float, float, float, float], size: tuple[float, float], where: str, pad: float):
    """The top-left pixel of a box of ``size`` at ``where`` (a PLACES key) inside ``box``, ``pad`` from its edges."""
    x0, y0, x1, y1 = box
    w, h = size
    vertical, horizontal = PLACES[where]
    x = {"left": x0 + pad, "right": x1 - pad - w, "center": (x0 + x1 - w) / 2}[horizontal]
    y = {"upper": y0 + pad, "lower": y1 - pad - h, "center": (y0 + y1 - h) / 2}[vertical]
    return x, y


INK_STEP = 4  # pixels between the picture's samples when weighing where a legend or a label goes
BOX_WEIGHT = 10**6  # a legend over a text box (the clearance's value) is worse than anything else


class Hiding:
    """What a box put on the picture would hide: the points of the drawn ``lines`` (pixels, every
    ~3 pixels along each, weighed as given: integer weights, so sums are exact in any order) and
    the inked pixels already on ``canvas`` (obstacles, outlines: darker than the band and the
    grid), sampled once for every box weighed."""

    def __init__(self, lines: Sequence[tuple[np.ndarray, float]], canvas: Canvas) -> None:
        weighed = [(_resampled(np.asarray(line, dtype=float).reshape(-1, 2), 3.0), w) for line, w in lines if len(line)]
        self.points = np.concatenate([p for p, _ in weighed]) if weighed else np.zeros((0, 2))
        self.weights = np.concatenate([np.full(len(p), float(w)) for p, w in weighed]) if weighed else np.zeros(0)
        self.ink = canvas.ink(INK_STEP)

    def of(self, boxes: Sequence[tuple[float, float, float, float]]) -> np.ndarray:
        """The weight hidden under each of ``boxes`` (x0, y0, x1, y1; the part inside the picture
        counts): inked samples plus weighed points."""
        if not boxes:
            return np.zeros(0)
        x0, y0, x1, y1 = (np.array(values, dtype=float) for values in zip(*boxes))
        px, py = self.points[:, 0], self.points[:, 1]
        inside = (px >= x0[:, None]) & (px <= x1[:, None]) & (py >= y0[:, None]) & (py <= y1[:, None])
        covered = inside @ self.weights  # every box's weighed points at once
        return np.array([self._inked(box) for box in boxes], dtype=float) + covered

    def _inked(self, box: tuple[float, float, float, float]) -> int:
        x0, y0, x1, y1 = box
        rows = slice(max(int(y0 // INK_STEP), 0), max(int(y1 // INK_STEP) + 1, 0))  # not from the far end
        columns = slice(max(int(x0 // INK_STEP), 0), max(int(x1 // INK_STEP) + 1, 0))
        return int(np.count_nonzero(self.ink[rows, columns]))


def best_place(
    size: tuple[float, float],
    pad: float,
    box: tuple[float, float, float, float],
    hiding: Hiding,
    boxes: Sequence[tuple[float, float, float, float]] = (),
) -> str:
    """Where in ``box`` a legend of ``size`` (``pad`` from the edges) hides least: what ``hiding``
    weighs and the text ``boxes`` it would cover; on ties, matplotlib's order of preference."""
    places = [corner(box, size, where, pad) for where in PLACES]
    hidden = hiding.of([(x, y, x + size[0], y + size[1]) for x, y in places])
    best, fewest = next(iter(PLACES)), None
    for k, where in enumerate(PLACES):
        left, top = places[k]
        right, bottom = left + size[0], top + size[1]
        badness = float(hidden[k])
        badness += BOX_WEIGHT * sum(b[0] < right and left < b[2] and b[1] < bottom and top < b[3] for b in boxes)
        if fewest is None or badness < fewest:
            best, fewest = where, badness
    return best


def _resampled(line: np.ndarray, step: float) -> np.ndarray:
    """Points along a polyline about ``step`` apart (its vertices among them)."""
    if len(line) < 2:
        return line
    counts = np.maximum(np.ceil(np.linalg.norm(np.diff(line, axis=0), axis=1) / step).astype(int), 1)
    starts = np.repeat(np.arange(len(counts)), counts)
    t = (np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)) / counts[starts]
    return np.vstack([line[starts] + t[:, None] * (line[starts + 1] - line[starts]), line[-1:]])
