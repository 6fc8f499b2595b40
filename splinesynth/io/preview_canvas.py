"""The previews' Agg canvas, with text drawn from a per-process cache of whole-string bitmaps.

matplotlib 3.11 draws text a glyph at a time from Python (a transform, a FreeType render and a
blend per glyph) and measures it again for every new canvas: on a preview's ~30 texts (title,
ticks, legend, labels) that is a third of the drawing. Here a string is rendered once in one
FreeType call (``draw_glyphs_to_bitmap``, matplotlib's own path before 3.11) and kept, with its
metrics, for every later preview of the process: tick values, legend entries and axis labels
recur from one design to the next in a batch. The bitmap is placed at a whole pixel (as
matplotlib placed text before 3.11), so a text looks the same whether it came from the cache
or not. Math text and anything but non-rotated or upright text take matplotlib's own path.

Imported only when drawing (it imports matplotlib).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import matplotlib as mpl
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg, get_hinting_flag
from matplotlib.font_manager import fontManager, get_font

CACHE_SIZE = 4096  # strings kept per process (a preview has ~30; the caches are emptied when full)


class _Rendered(NamedTuple):
    """A string laid out and rendered once: its metrics and its coverage bitmap, in pixels."""

    width: float
    height: float
    descent: float
    image: Any  # (rows, columns) uint8 coverage
    x_offset: float
    y_offset: float


# (text, font properties, dpi, antialiased) -> the string rendered
_STRINGS: dict[tuple[Any, ...], _Rendered] = {}
# (font properties, dpi) -> (line ascent, line descent, line gap) in pixels, or Nones
_HEIGHTS: dict[tuple[Any, ...], tuple[float | None, float | None, float | None]] = {}


def _remember(cache: dict, key: tuple[Any, ...], value: Any) -> Any:
    if len(cache) >= CACHE_SIZE:
        cache.clear()
    cache[key] = value
    return value


def _font_height_metrics(prop, dpi: float) -> tuple[float | None, float | None, float | None]:
    """What ``Text._get_layout`` computes without the hook: the OS/2 table's typographic line
    metrics, else the hhea table's, scaled to the font size at ``dpi``; Nones without either."""
    font: Any = get_font(fontManager._find_fonts_by_props(prop))  # its tables as dicts, typed by name
    for table_name, gap_key, ascent_key, descent_key in (
        ("OS/2", "sTypoLineGap", "sTypoAscender", "sTypoDescender"),
        ("hhea", "lineGap", "ascent", "descent"),
    ):
        table = font.get_sfnt_table(table_name)
        if table is not None:
            scale = prop.get_size_in_points() * dpi / 72 / font.get_sfnt_table("head")["unitsPerEm"]
            return table[ascent_key] * scale, -table[descent_key] * scale, table[gap_key] * scale
    return None, None, None


class CachedTextRenderer(RendererAgg):
    """RendererAgg whose plain text is measured and rendered once per process (see the module notes)."""

    def _rendered(self, s: str, prop, antialiased: bool = True) -> _Rendered:
        """The string laid out (one FreeType layout gives both its metrics and its bitmap)."""
        key = (s, prop.copy(), self.dpi, antialiased)  # a copy: FontProperties hash by their (mutable) state
        cached = _STRINGS.get(key)
        if cached is not None:
            return cached
        font = self._prepare_font(prop)
        font.set_text(s, 0, flags=get_hinting_flag())
        width, height = font.get_width_height()
        font.draw_glyphs_to_bitmap(antialiased=antialiased)
        x_offset, y_offset = font.get_bitmap_offset()
        rendered = _Rendered(
            width / 64.0,
            height / 64.0,
            font.get_descent() / 64.0,
            font.get_image().copy(),
            x_offset / 64.0,
            y_offset / 64.0,
        )
        return _remember(_STRINGS, key, rendered)

    def get_text_width_height_descent(self, s, prop, ismath):
        if ismath:
            return super().get_text_width_height_descent(s, prop, ismath)
        rendered = self._rendered(s, prop, bool(mpl.rcParams["text.antialiased"]))
        return rendered.width, rendered.height, rendered.descent

    def _get_font_height_metrics(self, prop):
        """A font's line ascent, descent and gap in pixels (the hook ``Text._get_layout`` asks
        first; matplotlib's own answer reads the font's tables again for every text)."""
        key = (prop.copy(), self.dpi)
        cached = _HEIGHTS.get(key)
        return cached if cached is not None else _remember(_HEIGHTS, key, _font_height_metrics(prop, self.dpi))

    def draw_text(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        if ismath or angle not in (0, 90) or (mtext is not None and mtext.get_fontfeatures()):
            return super().draw_text(gc, x, y, s, prop, angle, ismath, mtext)
        rendered = self._rendered(s, prop, bool(gc.get_antialiased()))
        radians = math.radians(angle)
        x = round(x + rendered.x_offset + rendered.descent * math.sin(radians))
        y = round(y + rendered.y_offset + rendered.descent * math.cos(radians))
        self._renderer.draw_text_image(rendered.image, x, y + 1, angle, gc)


class CachedTextCanvas(FigureCanvasAgg):
    """FigureCanvasAgg drawing with :class:`CachedTextRenderer`."""

    def get_renderer(self):
        w, h = self.get_width_height(physical=True)
        key = w, h, self.figure.dpi
        if self._lastKey != key:
            self.renderer = CachedTextRenderer(w, h, self.figure.dpi)
            self._lastKey = key
        return self.renderer


# a figure whose preview has been written, kept to draw the process's next one on (a batch worker
# draws one preview per design: a new figure, axes and ticks cost a third of a small preview)
_SPARE: list[Any] = []


def planar_figure(size: tuple[float, float], dpi: float, margins: dict[str, float]):
    """A figure of ``size`` inches at ``dpi`` on a :class:`CachedTextCanvas`, with one empty axes
    inside ``margins``: the spare one, emptied, when there is one, else a new one."""
    from matplotlib.figure import Figure

    while _SPARE:
        figure = _SPARE.pop()
        if tuple(figure.get_size_inches()) == tuple(size) and figure.dpi == dpi:
            _empty(figure.axes[0])
            return figure, figure.axes[0]
    figure = Figure(figsize=size, dpi=dpi)
    CachedTextCanvas(figure)
    figure.subplots_adjust(**margins)
    return figure, figure.add_subplot()


def recycle(figure) -> None:
    """Keep ``figure`` (from :func:`planar_figure`, its picture written and no longer used) for the next preview."""
    _SPARE[:] = [figure]


def _empty(ax) -> None:
    """Take out everything a preview added to ``ax`` (artists, legend, title, labels, limits), so
    that it draws what a new axes would; its ticks stay, to be moved and relabelled."""
    import matplotlib as mpl
    from matplotlib.transforms import Bbox

    for artist in [*ax.collections, *ax.lines, *ax.texts, *ax.artists, *ax.patches, *ax.images]:
        artist.remove()
    if ax.legend_ is not None:
        ax.legend_.remove()
    ax.set_title("", fontsize=mpl.rcParams["axes.titlesize"])
    ax.set_xlabel("")
    ax.set_ylabel("")
    ax.dataLim.set(Bbox.null())
    ax.ignore_existing_data_limits = True
    ax.set_autoscale_on(True)
