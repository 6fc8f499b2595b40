"""The output paths of a command checked before any work starts (a refusal after a long synthesis
wastes the run): a known format, not the input drawing nor its settings file, not given twice,
not a folder, and in a folder that exists and is writable or can be created. And, once the run is
done, what the summary says of the tube mesh a curve's .stl/.obj outputs hold."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from splinesynth.errors import ExportError, InputError
from splinesynth.io.writers import CURVE_WRITERS, WRITERS

RUN_LOG_SUFFIX = ".rrd"


def _same_file(a: Path, b: Path) -> bool:
    """Whether two paths name one file (also through links, when both exist)."""
    if a.resolve() == b.resolve():
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _writable_folder(target: Path) -> None:
    """InputError unless the nearest existing folder above ``target`` is a writable directory
    (the missing folders between are created when the file is written)."""
    folder = target.absolute().parent
    while not folder.exists():
        folder = folder.parent
    if not folder.is_dir():
        raise InputError(f"{target}: cannot create its folder: {folder} is a file")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{target}: the folder {folder} is not writable")


def _check_tube(source: Path, config: str | Path | None, target: Path, assignments: Sequence[str]) -> None:
    """InputError when ``target`` (.stl/.obj) is asked of a curve problem without ``[cost]
    tube_diameter`` in its settings (the sidecar or ``config``, and ``--set`` ``assignments``)."""
    from splinesynth.io.tube import HOW_TO_SET, settings_give_a_tube
    from splinesynth.model.settings import merge_settings, parse_assignments, read_settings

    sidecar = Path(config) if config else source.with_suffix(".toml")
    layers = [read_settings(sidecar)] if config or sidecar.is_file() else []
    settings = merge_settings(*layers, parse_assignments(assignments))
    if not settings_give_a_tube(settings):
        raise InputError(f"{target}: a curve's {target.suffix.lower()} is the tube swept around it: {HOW_TO_SET}")


def check_outputs(
    source: str | Path,
    config: str | Path | None,
    outputs: Sequence[str | Path],
    run_log: str | Path | None = None,
    assignments: Sequence[str] = (),
) -> None:
    """InputError (one line naming the file) for the first output that cannot be written:
    ``outputs`` by extension (io.writers.WRITERS), ``run_log`` an .rrd file; none may be ``source``,
    its settings file (``config``, else the ``.toml`` beside ``source``) or another output; a curve's
    .stl/.obj (its tube) needs ``[cost] tube_diameter`` in the settings or the ``--set`` assignments."""
    source = Path(source)
    protected = [("input drawing", source), ("config file", Path(config) if config else source.with_suffix(".toml"))]
    targets = [(Path(out), False) for out in outputs] + ([(Path(run_log), True)] if run_log is not None else [])
    seen: list[Path] = []
    for target, is_log in targets:
        ext = target.suffix.lower()
        if is_log and ext != RUN_LOG_SUFFIX:
            raise InputError(f"{target}: a run log must end in {RUN_LOG_SUFFIX}")
        if not is_log and ext not in WRITERS:
            raise InputError(f"{target}: unknown output format '{ext}'; known: {', '.join(sorted(WRITERS))}")
        for what, path in protected:
            if _same_file(target, path):
                raise InputError(f"{target}: refusing to overwrite the {what}")
        if any(_same_file(target, other) for other in seen):
            raise InputError(f"{target}: named twice as an output")
        if target.is_dir():
            raise InputError(f"{target}: is a folder, not a file")
        _writable_folder(target)
        if not is_log and ext in CURVE_WRITERS:
            _check_tube(source, config, target, assignments)
        seen.append(target)


def with_tube_check(record: dict[str, Any], result: Any, outputs: Sequence[Path]) -> dict[str, Any]:
    """The summary record with the tube mesh of a curve result written to .stl/.obj ``outputs``:
    its triangles and its common volume with the obstacles (``io.tube.check_tube``, made once and
    reused by the writers). Unchanged without such an output, or when the mesh cannot be made
    (the writer then says why, naming the file)."""
    tubes = [str(out) for out in outputs if Path(out).suffix.lower() in CURVE_WRITERS]
    if not tubes or getattr(result, "curve", None) is None or record.get("tube") is None:
        return record
    from splinesynth.io.tube import check_tube
    from splinesynth.model.summary import with_tube_mesh

    try:
        check = check_tube(result)
    except ExportError:
        return record
    return with_tube_mesh(record, tubes, len(check.mesh.faces), check.common_volume, check.mesh.excess)
