"""Output formats keyed by file extension (a registry), with atomic writes and the refusal to
overwrite the input drawing or its sidecar.

A writer is ``function(result, path) -> notes | None``: it writes to ``path`` (a temporary file
whose own extension is meaningless, so it must not guess the format from it) and may return
notes the user should read, such as "R12 drawing saved as R2000". ``write`` returns them in
:class:`Written` and also issues each as a UserWarning, which the CLI prints.
"""

from __future__ import annotations

import importlib
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from splinesynth.errors import ExportError, InputError
from splinesynth.io.atomic import atomic_path

if TYPE_CHECKING:
    from splinesynth.model.result import Result, SurfaceResult

# extension -> "module:function"; modules are imported only when their format is written.
WRITERS: dict[str, str] = {
    ".dxf": "splinesynth.io.dxf.write:write_dxf",
    ".json": "splinesynth.io.step_json:write_step_json",
    ".step": "splinesynth.io.step:write_step",
    ".stp": "splinesynth.io.step:write_step",
    ".png": "splinesynth.io.preview:write_preview",
    ".stl": "splinesynth.io.tessellation:write_stl",
    ".obj": "splinesynth.io.tessellation:write_obj",
}
# a curve result's .stl / .obj is the tube swept around it ([cost] tube_diameter), a surface's its tessellation
CURVE_WRITERS: dict[str, str] = {".stl": "splinesynth.io.tube:write_stl", ".obj": "splinesynth.io.tube:write_obj"}


@dataclass(frozen=True)
class Written:
    """A file written: its path and the notes its writer left (for the CLI summary). Usable as a
    path (``os.fspath``, ``str``)."""

    path: Path
    notes: tuple[str, ...] = ()

    def __fspath__(self) -> str:
        return os.fspath(self.path)

    def __str__(self) -> str:
        return str(self.path)


def writer_for(path: str | Path, result: Result | SurfaceResult | None = None):
    """The write function registered for a path's extension (for a curve ``result``, CURVE_WRITERS
    first); InputError for an unknown one."""
    ext = Path(path).suffix.lower()
    if ext not in WRITERS:
        raise InputError(f"{path}: unknown output format '{ext}'; known: {', '.join(sorted(WRITERS))}")
    curve_spec = CURVE_WRITERS.get(ext) if getattr(result, "curve", None) is not None else None
    module, func = (curve_spec or WRITERS[ext]).split(":")
    return getattr(importlib.import_module(module), func)


def _refuse_inputs(result: Result | SurfaceResult, path: Path) -> None:
    """InputError when ``path`` is the drawing or the sidecar the problem was read from."""
    target = path.resolve()
    for what, source in (("input drawing", result.problem.source), ("config file", result.problem.config)):
        if source is not None and target == Path(source).resolve():
            raise InputError(f"{path}: refusing to overwrite the {what}")


def write(result: Result | SurfaceResult, path: str | Path) -> Written:
    """Write ``result`` to ``path`` in the format its extension names, atomically (the folder is
    created; on failure nothing is left behind)."""
    path = Path(path)
    _refuse_inputs(result, path)
    func = writer_for(path, result)
    with atomic_path(path) as tmp:
        try:
            notes = func(result, tmp)
        except ExportError as exc:
            raise ExportError(f"{path}: {exc}") from None
        except OSError as exc:
            raise ExportError(f"{path}: cannot write ({exc})") from None
    written = Written(path, tuple(notes or ()))
    for note in written.notes:
        warnings.warn(f"{path}: {note}", UserWarning, stacklevel=2)
    return written
