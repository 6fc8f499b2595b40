"""A PNG file from an opaque RGBA canvas, encoded for speed: 8-bit RGB, every row with filter type
0 (none) and one zlib stream deflated by Intel's ISA-L (``isal``) at level 1. Drawings are flat
colour, which deflate handles well unfiltered: on a 1,000-piece sheet's preview this is about
twice as fast as Pillow at its fastest level (which chooses a filter per row) and the file about
15 % smaller; ISA-L then deflates a preview's 3.3 MB of rows in ~0.9 ms where the standard zlib
at level 1 takes ~6.8 ms, into a file ~8 % smaller. Read back by Pillow in the tests."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path
from typing import BinaryIO

import numpy as np
from isal import isal_zlib

SIGNATURE = b"\x89PNG\r\n\x1a\n"
LEVEL = 1  # ISA-L level (0-3)


def _chunk(kind: bytes, data: bytes) -> bytes:
    """One PNG chunk: length, type, data, CRC of type and data."""
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def _text_chunk(key: str, value: str) -> bytes:
    """A tEXt chunk (Latin-1), or an iTXt one (UTF-8) when the value is not Latin-1 (a file name)."""
    keyword = key.encode("latin-1")
    try:
        return _chunk(b"tEXt", keyword + b"\0" + value.encode("latin-1"))
    except UnicodeEncodeError:
        return _chunk(b"iTXt", keyword + b"\0\0\0\0\0" + value.encode("utf-8"))


def png_bytes(rgba: np.ndarray, text: dict[str, str] | None = None, dpi: float | None = None) -> bytes:
    """The PNG of ``rgba`` (height, width, 4) uint8, its alpha dropped (the canvas is opaque);
    ``text``: text entries (e.g. Title, Software; keys Latin-1); ``dpi``: the pixel density (pHYs)."""
    pixels = np.asarray(rgba)
    if pixels.dtype != np.uint8 or pixels.ndim != 3 or pixels.shape[2] not in (3, 4):
        raise ValueError(f"expected (height, width, 3 or 4) uint8 pixels, got {pixels.dtype} {pixels.shape}")
    height, width = pixels.shape[:2]
    rows = np.empty((height, 1 + 3 * width), dtype=np.uint8)
    rows[:, 0] = 0  # each row's filter: none
    if pixels.shape[2] == 3 and pixels.flags.c_contiguous:  # packed RGB rows: one copy
        rows[:, 1:] = pixels.reshape(height, 3 * width)
    else:
        rgb = rows[:, 1:].reshape(height, width, 3)
        for channel in range(3):  # one channel at a time: several times faster than one strided copy of three
            rgb[:, :, channel] = pixels[:, :, channel]
    parts = [SIGNATURE, _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))]
    if dpi is not None:
        per_metre = round(dpi / 0.0254)
        parts.append(_chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1)))
    for key, value in (text or {}).items():
        parts.append(_text_chunk(key, value))
    parts += [_chunk(b"IDAT", isal_zlib.compress(rows.data, LEVEL)), _chunk(b"IEND", b"")]
    return b"".join(parts)


def write_png(
    target: str | Path | BinaryIO, rgba: np.ndarray, text: dict[str, str] | None = None, dpi: float | None = None
) -> None:
    """Write :func:`png_bytes` to a path or an open binary file."""
    data = png_bytes(rgba, text, dpi)
    if isinstance(target, (str, Path)):
        Path(target).write_bytes(data)
    else:
        target.write(data)
