"""Opening a DXF file, with the damaged-file rule: a drawing is read as its author wrote it, or
refused.

- **Decimal commas.** Numbers such as ``-6,63671875`` (written by CAD programs in locales with a
  decimal comma) are read as the author meant them: before parsing, every value line of a
  floating-point group code that is exactly ``-?digits,digits`` gets a decimal point, with a
  warning naming the count and the first line. ezdxf alone would cut them at the comma.
- **Damaged files** that ``ezdxf.readfile`` cannot parse are read through ``ezdxf.recover``, with a
  note counting the fixes; when the recovery reports numbers it could not read (it keeps only
  the digits before the damage), the drawing would not be what was drawn, so the file is refused
  (InputError, exit 2) unless ``accept_damaged`` is given.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path

from splinesynth.errors import InputError
from splinesynth.io.dxf.entities import one_line

_COMMA_NUMBER = re.compile(rb"^[ \t]*-?\d+,\d+[ \t]*$")
_ANY_COMMA_NUMBER = re.compile(rb"(?m)^[ \t]*-?\d+,\d+[ \t]*\r?$")
_BINARY = b"AutoCAD Binary DXF"


def is_float_code(code: int) -> bool:
    """Group codes whose values are floating-point numbers (points, distances, angles, scales)."""
    return 10 <= code <= 59 or 110 <= code <= 149 or 210 <= code <= 239 or 460 <= code <= 469 or 1010 <= code <= 1059


def comma_decimals(data: bytes) -> tuple[bytes, int, tuple[int, bytes] | None]:
    """(the text with decimal commas in floating-point values turned into points, how many, (line
    number, original value) of the first). Tags are read as (code line, value line) pairs from the
    top, as DXF defines them; a binary DXF is returned unchanged."""
    if data.startswith(_BINARY) or not _ANY_COMMA_NUMBER.search(data):
        return data, 0, None
    lines = data.splitlines(keepends=True)
    count, first = 0, None
    for k in range(1, len(lines), 2):
        value = lines[k]
        if b"," not in value or not _COMMA_NUMBER.match(value.rstrip(b"\r\n")):
            continue
        try:
            code = int(lines[k - 1])
        except ValueError:
            continue
        if is_float_code(code):
            if first is None:
                first = (k + 1, value.strip())
            lines[k] = value.replace(b",", b".")
            count += 1
    return (b"".join(lines) if count else data), count, first


@contextlib.contextmanager
def _ezdxf_log_quiet() -> Iterator[None]:
    """ezdxf logs every repaired value; the note about the recovery says it once."""
    logger = logging.getLogger("ezdxf")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


@contextlib.contextmanager
def _readable(path: Path, notes: list[str]) -> Iterator[Path]:
    """The file to parse: ``path``, or a temporary copy with its decimal commas repaired."""
    data = path.read_bytes()
    fixed, count, first = comma_decimals(data)
    if not count:
        yield path
        return
    assert first is not None
    line, value = first
    notes.append(
        f"{path}: {count} numbers written with a decimal comma (first {value.decode(errors='replace')!r} "
        f"on line {line}); read with a decimal point, as the author meant them"
    )
    handle, name = tempfile.mkstemp(suffix=".dxf", prefix="splinesynth-")
    try:
        with os.fdopen(handle, "wb") as out:
            out.write(fixed)
        yield Path(name)
    finally:
        with contextlib.suppress(OSError):
            os.unlink(name)


def load_document(path: str | Path, accept_damaged: bool = False):
    """(ezdxf document, notes): ``ezdxf.readfile`` (text or binary DXF, decimal commas repaired),
    falling back to ``ezdxf.recover`` for damaged files (the notes say how much it repaired).
    InputError naming the file when neither can read it, or when the recovery lost numbers and
    ``accept_damaged`` is not given."""
    import ezdxf
    from ezdxf import recover
    from ezdxf.audit import AuditError

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    notes: list[str] = []
    try:
        with _readable(path, notes) as source, _ezdxf_log_quiet():
            try:
                return ezdxf.readfile(source), notes
            except OSError as exc:  # ezdxf says "not a DXF file" with an IOError too
                reason = (
                    f"cannot read the file ({exc.strerror})"
                    if exc.errno
                    else f"not a readable DXF file ({one_line(exc)})"
                )
                raise InputError(f"{path}: {reason}") from None
            except Exception as exc:  # noqa: BLE001 -- the parser fails on damage in many ways (even StopIteration)
                first = one_line(exc)
            try:
                doc, auditor = recover.readfile(source)
            except Exception as exc:  # noqa: BLE001 -- and so does the recover loader on garbage
                raise InputError(
                    f"{path}: not a readable DXF file ({first}; recovery failed: {one_line(exc)})"
                ) from None
    except OSError as exc:  # reading the bytes, or the repaired copy
        raise InputError(f"{path}: cannot read the file ({exc.strerror or one_line(exc)})") from None
    lost = [e for e in auditor.errors if e.code == AuditError.INVALID_FLOATING_POINT_VALUE]
    if lost and not accept_damaged:
        raise InputError(
            f"{path}: damaged DXF ({first}): ezdxf.recover could not read {len(lost)} numbers (coordinates, sizes, angles) "
            f"(first: {lost[0].message}); refused, as the drawing read would not be the one drawn "
            f"(--accept-damaged reads it anyway)"
        )
    notes.append(
        f"{path}: damaged DXF ({first}); read with ezdxf.recover: "
        f"{len(auditor.fixes)} fixes, {len(auditor.errors)} unrecoverable errors"
        + (f" (first: {lost[0].message}; accepted with --accept-damaged)" if lost else "")
    )
    return doc, notes
