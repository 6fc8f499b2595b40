"""One design of a batch, as it runs in a worker (a local process or a Dask worker).

A task carries the bytes of the drawing and of its settings file, and the outcome carries the row
of the summary and the bytes of every output file: the worker needs no shared file system and
never writes into the output folder; the client writes the files (atomically) and the summary.
Inside the worker the inputs are copied into a private temporary folder; the names the user gave
them are put back into the problem, the messages and the outputs, so a design gives the same
files on every executor and machine.

A task may leave some formats (the preview and the run log: ``CLIENT_FORMATS``) to the client:
the outcome then carries the result instead of their bytes, and :func:`finish` draws them where
the client is (``batch.pool``: the drawing's imports and caches paid once for the batch instead
of in every worker), giving the files, notes and errors the worker would have given.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from splinesynth.errors import ExportError, InputError, SynthError
from splinesynth.io.writers import CURVE_WRITERS
from splinesynth.model.result import ALL_COST_TERMS

STATUSES = ("ok", "infeasible", "failed")
RRD = "rrd"  # the run log is a format name in --formats, written by io.runlog, not io.writers
CLIENT_FORMATS = ("png", RRD)  # the formats a worker may leave to the client (Task.deferred)
TUBE_FORMATS = tuple(ext.lstrip(".") for ext in CURVE_WRITERS)  # a curve's stl/obj: the tube of [cost] tube_diameter


@dataclass(frozen=True)
class Task:
    """What a worker needs for one design. ``formats`` are extensions without the dot;
    ``import_options`` the reader's options of the batch command (``--units``, ...) as pairs;
    ``deferred`` the formats (among ``formats``) that the client draws itself with :func:`finish`."""

    index: int
    path: str
    source: str
    data: bytes
    config: str | None
    config_data: bytes | None
    formats: tuple[str, ...]
    input_hash: str
    settings_hash: str
    import_options: tuple[tuple[str, Any], ...] = ()
    deferred: tuple[str, ...] = ()


@dataclass(frozen=True)
class Outcome:
    """A finished design: its summary row and its output files (format -> bytes); with deferred
    formats, until :func:`finish` drew them, also the result (with the user's names)."""

    row: dict[str, Any]
    files: dict[str, bytes] = field(default_factory=dict)
    result: Any = None


def base_row(task: Task) -> dict[str, Any]:
    """The row fields known before the run."""
    return {
        "path": task.path,
        "status": "failed",
        "error": "",
        **{term: None for term in ALL_COST_TERMS},
        "clearance": None,
        "tolerance": None,
        "evaluations": None,
        "seconds": None,
        "seed": None,
        "wall_seconds": None,
        "input_hash": task.input_hash,
        "config": task.config or "",
        "settings_hash": task.settings_hash,
        "outputs": [],
        "notes": "",
        "resumed": False,
    }


def _finite(value: float) -> float | None:
    """A float for the summary (JSON has no nan/inf: None stands for them)."""
    value = float(value)
    return value if math.isfinite(value) else None


def failed(task: Task, message: str, wall_seconds: float | None = None) -> Outcome:
    """An outcome without files: the design could not be run (or ran out of time)."""
    return Outcome({**base_row(task), "error": message, "wall_seconds": wall_seconds})


def infeasibility(result) -> str:
    """Why a finished run is infeasible, in a line: where the curve (or surface) comes too close."""
    problem, i, c = result.problem, result.clearance_obstacle, result.clearance
    where = f"obstacle {i}" + (f" ({problem.obstacles[i].source})" if 0 <= i < len(problem.obstacles) else "")
    if hasattr(result, "surface"):
        u, v = result.clearance_point
        what = (
            "the surface passes inside"
            if c < 0
            else f"clearance {c:.4g} is below the tolerance {problem.cost.tolerance:.4g} near"
        )
        return f"{what} {where} at (u, v) = ({u:.4g}, {v:.4g})" + (f": clearance {c:.4g}" if c < 0 else "")
    u = result.clearance_parameter
    lo, hi = result.curve.domain
    if c < 0:
        end = u <= lo + 1e-9 * (hi - lo) or u >= hi - 1e-9 * (hi - lo)
        what = "a fixed end of the curve lies inside" if end else "the curve passes inside"
        return f"{what} {where}: clearance {c:.4g}"
    return f"clearance {c:.4g} is below the tolerance {problem.cost.tolerance:.4g} near {where}"


def _materialize(task: Task, folder: Path) -> tuple[Path, Path | None]:
    """Copy the inputs into ``folder`` under their own file names."""
    (folder / "in").mkdir()
    local = folder / "in" / Path(task.source).name
    local.write_bytes(task.data)
    config = None
    if task.config_data is not None:
        assert task.config is not None  # discovery reads a settings file's bytes only with its name
        (folder / "cfg").mkdir()
        config = folder / "cfg" / Path(task.config).name
        config.write_bytes(task.config_data)
    return local, config


def _relabel(problem, local: Path, local_config: Path | None, task: Task):
    """The problem with the user's names for the drawing and the settings file."""
    obstacles = tuple(
        dataclasses.replace(o, source=o.source.replace(str(local), task.source)) for o in problem.obstacles
    )
    config = task.config if local_config is not None and problem.config is not None else None
    return dataclasses.replace(problem, source=task.source, config=config, obstacles=obstacles)


def _render(task: Task, local_result, result, folder: Path | None, formats: tuple[str, ...]) -> dict[str, bytes]:
    """``formats`` as bytes. The preview and the run log (CLIENT_FORMATS) are made in memory; the
    others are written into ``folder`` and read back (needed only for them). The DXF writer copies
    the input drawing from the problem's source, so it gets the local copy; the others only name
    the source and get the user's name."""
    files = {}
    for fmt in formats:
        name = f"{Path(task.source).stem}.{fmt}"
        if fmt in CLIENT_FORMATS:
            files[fmt] = _drawn(result, fmt, name)
            continue
        from splinesynth.io.writers import write

        assert folder is not None  # only the client formats are made without one
        target = folder / "out" / name
        write(local_result if fmt == "dxf" else result, target)
        files[fmt] = target.read_bytes()
    return files


def _drawn(result, fmt: str, name: str) -> bytes:
    """The preview (png) or run log (rrd) of ``result`` as bytes; an ExportError names the file ``name``."""
    try:
        if fmt == RRD:
            from splinesynth.io.runlog.curve import rrd_bytes

            return rrd_bytes(result)
        from splinesynth.io.preview import preview_png

        return preview_png(result)
    except ExportError as exc:
        raise ExportError(f"{name}: {exc}") from None


def tube_formats(formats: tuple[str, ...]) -> list[str]:
    """The formats among ``formats`` that are a curve's swept tube (stl, obj)."""
    return [fmt for fmt in formats if fmt in TUBE_FORMATS]


def _refuse_tubeless(task: Task, problem) -> None:
    """InputError, before the synthesis, when the formats ask for a curve's tube (.stl/.obj) and the
    design's settings set no ``[cost] tube_diameter`` (a surface's .stl is its tessellation)."""
    wanted = tube_formats(task.formats)
    if not wanted or hasattr(problem, "initial_surface") or problem.cost.tube_diameter is not None:
        return
    where = task.config or f"its sidecar {Path(task.source).with_suffix('.toml').name} or a splinesynth.toml above it"
    raise InputError(
        f"{task.source}: no tube_diameter: --formats {','.join(wanted)} asks for the tube swept around the curve; "
        f"set [cost] tube_diameter in {where}"
    )


def _run(task: Task, folder: Path) -> Outcome:
    from splinesynth import load_problem, synthesize

    local, local_config = _materialize(task, folder)
    problem = load_problem(local, config=local_config, import_options=dict(task.import_options))
    _refuse_tubeless(task, problem)
    local_result = synthesize(problem)
    result = dataclasses.replace(local_result, problem=_relabel(problem, local, local_config, task))
    files = _render(task, local_result, result, folder, tuple(f for f in task.formats if f not in task.deferred))
    row = base_row(task)
    row.update({term: _finite(value) for term, value in result.cost.items()})  # length or area
    row.update(
        status="ok" if result.feasible else "infeasible",
        error="" if result.feasible else infeasibility(result),
        clearance=_finite(result.clearance),
        tolerance=_finite(float(problem.cost.tolerance)),  # a length: the problem resolved it
        evaluations=int(result.evaluations),
        seconds=float(result.seconds),
        seed=int(result.seed),
    )
    return Outcome(row, files, result if task.deferred else None)


def _cleaner(names: dict[str, str]):
    """A function that puts the user's names back into a message (``names``: local -> user's)."""

    def clean(text: str) -> str:
        for local, user in names.items():
            text = text.replace(local, user)
        return text

    return clean


def _notes(caught, clean) -> list[str]:
    """The distinct messages of the warnings ``caught``, in order, with the user's names."""
    return list(dict.fromkeys(clean(str(w.message)) for w in caught))


def run_design(task: Task) -> Outcome:
    """Run one design; never raises for a bad design: the row says why it failed (an InputError's
    message or a writer's ExportError, which names the file by its own name, else the exception's
    type and message). Writer notes land in the row's notes."""
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="splinesynth-batch-") as tmp:
        names = {str(Path(tmp) / "in" / Path(task.source).name): task.source, os.path.join(tmp, "out", ""): ""}
        if task.config is not None:
            names[str(Path(tmp) / "cfg" / Path(task.config).name)] = task.config
        clean = _cleaner(names)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                outcome = _run(task, Path(tmp))
            except (InputError, ExportError) as exc:
                outcome = failed(task, clean(str(exc)))
            except Exception as exc:  # noqa: BLE001 -- a failing design must not stop the batch
                outcome = failed(task, clean(f"{type(exc).__name__}: {exc}"))
        notes = "; ".join(_notes(caught, clean))
    outcome.row.update(wall_seconds=time.perf_counter() - start, notes=notes)
    return outcome


def finish(task: Task, outcome: Outcome) -> Outcome:
    """The outcome with its deferred formats drawn here from its result (in ``task.formats``'
    order among the worker's files), or failed as :func:`run_design` fails a design whose writer
    fails; the drawing's time is added to the row's wall time, its warnings to the notes."""
    if outcome.result is None:
        return outcome
    start = time.perf_counter()
    error = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            drawn = _render(task, outcome.result, outcome.result, None, task.deferred)  # in memory: no folder
        except (InputError, ExportError) as exc:
            error = str(exc)
        except Exception as exc:  # noqa: BLE001 -- a failing design must not stop the batch
            error = f"{type(exc).__name__}: {exc}"
    earlier = outcome.row["notes"].split("; ") if outcome.row["notes"] else []
    notes = list(dict.fromkeys(earlier + _notes(caught, str)))  # joined again: the worker's string
    wall = (outcome.row["wall_seconds"] or 0.0) + time.perf_counter() - start
    if error is not None:
        done = failed(task, error, wall)
        done.row.update(notes="; ".join(notes))
        return done
    files = {fmt: outcome.files[fmt] if fmt in outcome.files else drawn[fmt] for fmt in task.formats}
    return Outcome({**outcome.row, "wall_seconds": wall, "notes": "; ".join(notes)}, files)


def warm_up(formats: tuple[str, ...]) -> None:
    """Pay once per worker process what every design needs the first time: numba's cached
    kernels, ezdxf's reader, the writers' imports and caches (fonts, rerun), by running a tiny
    design made here, so that no real design's time or timeout includes them."""
    import io

    import ezdxf

    doc = ezdxf.new("R2000")
    msp = doc.modelspace()
    msp.add_lwpolyline([(1, -1), (2, -1), (2, 1), (1, 1)], close=True, dxfattribs={"layer": "OBSTACLES"})
    msp.add_lwpolyline([(0, 0), (3, 0)], dxfattribs={"layer": "PATH"})
    stream = io.StringIO()
    doc.write(stream)
    task = Task(
        -1,
        "warm-up.dxf",
        "warm-up.dxf",
        stream.getvalue().encode(),
        "warm-up.toml",
        b"[anneal]\nouter_max = 2\n" + (b"[cost]\ntube_diameter = 0.1\n" if tube_formats(formats) else b""),
        formats,
        "",
        "",
    )
    row = run_design(task).row
    if row["status"] == "failed":
        raise SynthError(f"the worker's warm-up run failed: {row['error']}")
