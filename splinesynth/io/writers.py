"""Output formats keyed by file extension (a registry), with atomic writes and the refusal to
overwrite the input drawing."""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ExportError, InputError
from .atomic import atomic_path

if TYPE_CHECKING:
    from ..result import Result

# extension -> "module:function"; each function writes ``result`` to the path it is given.
WRITERS: dict[str, str] = {
    ".dxf": "splinesynth.io.dxf_writer:write_dxf",
}


def writer_for(path: str | Path):
    """The write function registered for a path's extension; InputError for an unknown one."""
    ext = Path(path).suffix.lower()
    if ext not in WRITERS:
        raise InputError(f"{path}: unknown output format '{ext}'; known: {', '.join(sorted(WRITERS))}")
    module, func = WRITERS[ext].split(":")
    return getattr(importlib.import_module(module), func)


def write(result: "Result", path: str | Path) -> Path:
    """Write ``result`` to ``path`` in the format its extension names, atomically."""
    path = Path(path)
    source = result.problem.source
    if source is not None and path.resolve() == Path(source).resolve():
        raise InputError(f"{path}: refusing to overwrite the input drawing")
    func = writer_for(path)
    with atomic_path(path) as tmp:
        try:
            func(result, tmp)
        except OSError as exc:
            raise ExportError(f"{path}: cannot write ({exc})") from None
    return path
