"""One batch run over a folder of designs: plan it (which designs ``--resume`` may skip), hand
the tasks to the local pool or a Dask cluster, write what the workers return atomically, and keep
the summary right when the run is interrupted. A design that fails is a row that says why, never
the end of the batch.

The pieces: discovery (designs, settings files, hashes), task (one design in a worker: bytes in,
row and bytes out), pool / dask_cluster (executors), report (summary.json, summary.csv,
index.html), progress (bar or plain lines).
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from pathlib import Path
from types import FrameType
from typing import Any

from splinesynth._version import __version__
from splinesynth.errors import InputError

CHECKPOINT = 10.0  # seconds between summary.json/csv rewrites during a run, for --resume after a crash


def parse_formats(text: str | None) -> tuple[str, ...]:
    """Output formats as extensions without the dot; InputError for an unknown one."""
    from splinesynth.batch.task import RRD
    from splinesynth.io.writers import WRITERS

    known = [ext.lstrip(".") for ext in WRITERS] + [RRD]
    if text is None:
        return tuple(f for f in ("dxf", "json", "png", RRD) if f in known)
    formats = tuple(dict.fromkeys(f.strip().lower().lstrip(".") for f in text.split(",") if f.strip()))
    unknown = [f for f in formats if f not in known]
    if unknown or not formats:
        raise InputError(
            f"--formats {text!r}: unknown format {', '.join(unknown) or '(none given)'}; "
            f"known: {', '.join(sorted(known))}"
        )
    return formats


def may_have_a_tube(design) -> bool:
    """Whether a design's settings file can give its .stl/.obj: a ``[cost] tube_diameter`` (a curve's
    tube) or a ``[surface]`` (a patch's tessellation). A settings file that cannot be read cannot."""
    from splinesynth.io.tube import settings_give_a_tube
    from splinesynth.model.settings import read_settings

    if design.config is None:
        return False
    try:
        settings = read_settings(design.config)
    except InputError:
        return False
    return settings_give_a_tube(settings)


def refuse_tubeless(designs: list, formats: tuple[str, ...], root: Path) -> None:
    """InputError before any design runs when the formats ask for a tube (stl, obj) that no design
    can have; the designs without one among others get a failed row each (``batch.task``)."""
    from splinesynth.batch.task import tube_formats

    wanted = tube_formats(formats)
    if wanted and not any(may_have_a_tube(design) for design in designs):
        raise InputError(
            f"--formats {','.join(formats)}: no design under {root} sets [cost] tube_diameter (a curve's "
            f"{'/'.join(wanted)} is the tube swept around it) or has a [surface]; set it in their settings, e.g. "
            f"tube_diameter = 6 under [cost] in {root / 'splinesynth.toml'}, or leave {','.join(wanted)} out"
        )


def default_jobs() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


@contextlib.contextmanager
def deferred_interrupt() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM until the block is done (the files of one design are renamed
    together); then deliver the first one to the handler that was in place."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []
    held = (signal.SIGINT, signal.SIGTERM)
    previous: dict[int, Callable[[int, FrameType | None], Any] | int | None] = {
        sig: signal.signal(sig, lambda signum, frame: received.append(signum)) for sig in held
    }
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if received:
            first = received[0]
            handler = previous[first]
            if callable(handler):
                handler(first, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(first)


def store(outdir: Path, base: str, outcome, inputs: set[Path]) -> dict[str, Any]:
    """Write a design's files under ``outdir`` atomically; its row with the outputs listed."""
    from splinesynth.io.atomic import atomic_path

    row = dict(outcome.row)
    written = []
    try:
        with deferred_interrupt(), contextlib.ExitStack() as stack:
            for fmt, data in outcome.files.items():
                rel = f"{base}.{fmt}"
                if (outdir / rel).resolve() in inputs:
                    raise InputError(f"{outdir / rel}: refusing to overwrite an input design")
                if not (outdir / rel).resolve().is_relative_to(outdir.resolve()):
                    raise InputError(f"{outdir / rel}: refusing to write outside OUTDIR (a symlink leads out)")
                stack.enter_context(atomic_path(outdir / rel)).write_bytes(data)
                written.append(rel)
    except (OSError, InputError) as exc:
        row.update(status="failed", error=f"cannot write the outputs: {exc}")
        written = []
    row["outputs"] = written
    return row


def _resumable(old: dict[str, Any] | None, input_hash: str, settings: str, outdir: Path) -> bool:
    return bool(
        old
        and old.get("status") in ("ok", "infeasible")
        and old.get("input_hash") == input_hash
        and old.get("settings_hash") == settings
        and old.get("outputs")
        and all((outdir / rel).is_file() for rel in old["outputs"])
    )


def _task(index: int, design, root: Path, formats: tuple[str, ...], options: dict):
    """The task of a design, its hashes computed from the very bytes it carries."""
    from splinesynth.batch.discovery import settings_hash, sha256
    from splinesynth.batch.task import Task

    data = design.source.read_bytes()
    config_data = design.config.read_bytes() if design.config is not None else None
    return Task(
        index,
        design.path,
        str(design.source),
        data,
        str(design.config) if design.config is not None else None,
        config_data,
        formats,
        sha256(data),
        settings_hash(design.config, config_data, root, options),
        tuple(sorted(options.get("import", {}).items())),
    )


def plan(
    designs: list, root: Path, outdir: Path, formats: tuple[str, ...], options: dict, resume: bool
) -> tuple[dict[str, dict[str, Any]], list[tuple[int, Any]]]:
    """Rows carried over by ``--resume`` (path -> row) and the designs to run (index, design), in
    the order to hand them out (:func:`longest_first`). A design that cannot be read is a failed
    row, not the end of the batch."""
    from splinesynth.batch.report import read_previous

    earlier = read_previous(outdir)
    previous = earlier if resume else {}
    rows, todo = {}, []
    for index, design in enumerate(designs):
        try:
            task = _task(index, design, root, formats, options)
        except OSError as exc:
            rows[design.path] = unreadable(index, design, formats, exc)
            continue
        old = previous.get(design.path)
        if old is not None and _resumable(old, task.input_hash, task.settings_hash, outdir):
            rows[design.path] = {**old, "resumed": True}
        else:
            todo.append((index, design))
    return rows, longest_first(todo, earlier)


def longest_first(todo: list[tuple[int, Any]], earlier: dict[str, dict[str, Any]]) -> list[tuple[int, Any]]:
    """The designs in the order that leaves the workers least idle at the batch's end: the longest
    first (a long design handed out last runs alone while the other workers wait). A design's
    length is the wall time an earlier run into the same folder took (its summary.json); without
    one, a mesh (3D: decomposed and annealed in space) comes before the drawings, which keep
    their order after the designs with a time."""

    from splinesynth.io.readers import MESH_SUFFIXES

    def expected(item: tuple[int, Any]) -> float:
        seconds = earlier.get(item[1].path, {}).get("wall_seconds")
        if isinstance(seconds, (int, float)) and seconds >= 0:
            return float(seconds)
        return math.inf if Path(item[1].path).suffix.lower() in MESH_SUFFIXES else -1.0

    return sorted(todo, key=expected, reverse=True)  # stable: equal ones keep the discovery order


def unreadable(index: int, design, formats: tuple[str, ...], exc: OSError) -> dict[str, Any]:
    """The row of a design whose file (or settings file) cannot be read."""
    from splinesynth.batch.task import Task, failed

    task = Task(index, design.path, str(design.source), b"", None, None, formats, "", "")
    return failed(task, f"cannot read {exc.filename or design.source}: {exc.strerror or exc}").row


def run_batch(
    root: str | Path,
    outdir: str | Path,
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    formats: tuple[str, ...] | None = None,
    timeout: float | None = None,
    import_options: dict[str, Any] | None = None,
) -> int:
    """Plan, run, store, report (``formats``: extensions without the dot, default ``parse_formats(None)``). Ctrl-C:
    workers stopped, the summary written for the designs finished so far (``complete: false``),
    KeyboardInterrupt re-raised for the CLI's exit status."""
    from splinesynth.batch.discovery import discover
    from splinesynth.batch.progress import Progress
    from splinesynth.batch.report import write_reports, write_summary

    root, outdir = Path(root), Path(outdir)
    if outdir.resolve() == root.resolve():
        raise InputError(f"{outdir}: OUTDIR must not be DIR (the outputs would mix with the designs)")
    if jobs is not None and jobs < 1:
        raise InputError(f"--jobs {jobs}: must be at least 1")
    if timeout is not None and not timeout > 0:
        raise InputError(f"--timeout {timeout}: must be > 0 seconds")
    formats = parse_formats(None) if formats is None else formats
    designs = discover(root, exclude=outdir)
    if not designs:
        from splinesynth.batch.discovery import DESIGN_SUFFIXES

        raise InputError(f"{root}: no designs ({', '.join('*' + s for s in DESIGN_SUFFIXES)}) found")
    refuse_tubeless(designs, formats, root)
    options = {"formats": list(formats), "version": __version__, "import": dict(import_options or {})}
    rows, todo = plan(designs, root, outdir, formats, options, resume)

    def tasks() -> Iterator:  # read again when handed out: only the designs in flight are in memory
        for index, design in todo:
            try:
                task = _task(index, design, root, formats, options)
            except OSError as exc:  # gone since the plan
                rows[design.path] = unreadable(index, design, formats, exc)
                progress.update(rows[design.path])
                continue
            yield task

    jobs = max(1, min(jobs or default_jobs(), len(todo)))
    if scheduler:
        from splinesynth.batch.dask_cluster import connect, run_dask

        client = connect(scheduler, formats)
        executor, outcomes = f"dask {scheduler}", run_dask(tasks(), client, formats, timeout)
    else:
        from splinesynth.batch.pool import run_local

        executor = f"local, {jobs} worker process{'es' if jobs > 1 else ''}"
        outcomes = run_local(tasks(), jobs, formats, timeout)
    record = {
        "version": __version__,
        "dir": str(root),
        "formats": list(formats),
        "executor": executor,
        "options": {"resume": bool(resume), "timeout": timeout},
        "started": datetime.now(UTC).isoformat(timespec="seconds"),
        "complete": False,
    }
    by_path = {design.path: design for _, design in todo}
    inputs = {d.source.resolve() for d in designs}
    progress = Progress(len(todo), skipped=sum(bool(r["resumed"]) for r in rows.values()))
    start = last_checkpoint = time.monotonic()
    try:
        for outcome in outcomes:
            design = by_path[outcome.row["path"]]
            row = store(outdir, design.output_base, outcome, inputs)
            rows[design.path] = row
            progress.update(row)
            if time.monotonic() - last_checkpoint > CHECKPOINT:
                write_summary(outdir, list(rows.values()), {**record, "finished": ""})
                last_checkpoint = time.monotonic()
        record["complete"] = True
    finally:
        progress.close()
        outcomes.close()
        record["finished"] = datetime.now(UTC).isoformat(timespec="seconds")
        record["seconds"] = round(time.monotonic() - start, 3)
        with deferred_interrupt():
            write_reports(outdir, list(rows.values()), record)
    tally = {s: sum(r["status"] == s for r in rows.values()) for s in ("ok", "infeasible", "failed")}
    resumed = sum(bool(r.get("resumed")) for r in rows.values())
    print(
        f"{len(rows)} designs: {tally['ok']} ok, {tally['infeasible']} infeasible, {tally['failed']} failed "
        f"({resumed} skipped as unchanged) in {record['seconds']:.1f} s; report: {outdir / 'index.html'}"
    )
    return 0
