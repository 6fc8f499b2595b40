"""What ``synth`` says while it works: a notice when the numba kernels have to be compiled (the
first run in an environment, or after an upgrade), the compile (or the ~1 s load from numba's
cache) timed apart from the search by a tiny warm-up synthesis, and a progress bar over the
restarts of a run longer than a few seconds (tqdm on stderr, only when stderr is a terminal).

Compilation is detected from numba's own on-disk cache: a cached kernel whose index file is
missing, from another numba version, or older than its source (numba's staleness rule) is
compiled on its first call. The check imports the kernel modules (not numba's compiler)."""

from __future__ import annotations

import contextlib
import importlib
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, TextIO

COMPILE_NOTICE = "compiling the synthesis kernels once, ~30 s (later runs load them from the cache)"
PROGRESS_AFTER = 2.0  # seconds before a run shows its progress bar
PROGRESS_REFRESH = 0.25  # seconds between updates of the bar

# by kind of problem: the module that runs it and the clearance module that certifies it
KIND_MODULES = {
    "curve2d": ("splinesynth.pipeline.curve", "splinesynth.geometry.clearance"),
    "curve3d": ("splinesynth.pipeline.curve", "splinesynth.geometry.clearance3d", "splinesynth.pipeline.routes3d_grid"),
    "surface": ("splinesynth.pipeline.surface", "splinesynth.geometry.clearance3d"),
}
# the warm-up problems that compile every kernel a kind's check looks at (a patch's clearance
# module also certifies 3D curves)
WARM_UPS = {"curve2d": ("curve2d",), "curve3d": ("curve3d",), "surface": ("curve3d", "surface")}
_KERNELS = "splinesynth.pipeline.kernels."
_CHECKED = (_KERNELS, "splinesynth.geometry.clearance", "splinesynth.pipeline.routes3d_grid")  # checked kernels' homes


def problem_kind(problem: Any) -> str:
    """``"curve2d"``, ``"curve3d"`` or ``"surface"``: the kernels a problem needs."""
    if getattr(problem, "initial_surface", None) is not None:
        return "surface"
    return f"curve{problem.dim}d"


def _cached_dispatchers(kind: str) -> list[Any]:
    """The numba functions with ``cache=True`` a run of this kind compiles: every kernel (one
    cost serves curves and surfaces, so they compile together) and the functions of the kind's
    clearance module (its own and those it imports from the 2D one). The small distance helpers
    are left out: their callers' cached code holds them, and some are called only off the main
    path. Imported here; nothing is compiled."""
    modules = [importlib.import_module(name) for name in KIND_MODULES[kind]]
    modules += [m for name, m in list(sys.modules.items()) if name.startswith(_KERNELS) and m is not None]
    found = {
        id(v): v
        for m in modules
        for v in vars(m).values()
        if hasattr(getattr(v, "_cache", None), "_cache_file") and str(getattr(v, "__module__", "")).startswith(_CHECKED)
    }
    return list(found.values())


def _is_cached(dispatcher: Any) -> bool:
    """Whether numba's index for this function lists a compiled version that is still valid
    (same numba version, source unchanged since). Unknown layouts of numba count as cached."""
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # a numba without this private layout: do not claim a compile
        return True


def cold_kernels(kind: str) -> list[str]:
    """The cached kernels of a problem kind (see :func:`problem_kind`) that numba would compile
    on their first call, as ``module.function`` names; empty when all load from the cache."""
    return sorted(
        f"{d.__module__}.{d.__name__}"
        for d in _cached_dispatchers(kind)
        if not _is_cached(d)
        and getattr(d, "targetoptions", {}).get("inline") != "always"  # inlined: no cache of its own
    )


def warm_up_problem(kind: str) -> Any:
    """A tiny problem of this kind (one obstacle, one short anneal) whose synthesis calls every
    kernel the real run calls, so that compiling them is timed apart from the search."""
    import numpy as np

    from splinesynth.geometry.obstacles import Obstacle
    from splinesynth.model.problem import make_problem

    settings: dict[str, dict[str, Any]] = {
        "anneal": {"restarts": 1, "outer_max": 2, "seed": 1},
        "cost": {"tolerance": 0.5, "samples": 9},
    }
    if kind == "curve2d":
        square = Obstacle.from_polygon([[4.0, -1.0], [6.0, -1.0], [6.0, 1.0], [4.0, 1.0]], source="warm-up")
        return make_problem([square], [[0.0, 2.0], [10.0, 2.0]], settings, where="warm-up")
    corners = np.array([[x, y, z] for x in (4.0, 6.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)])
    faces = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1]]
    faces += [[2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    box = Obstacle.from_mesh(corners, np.array(faces), [corners], source="warm-up")
    if kind == "curve3d":
        return make_problem([box], [[0.0, 0.0, 2.0], [10.0, 0.0, 2.0]], settings, where="warm-up")
    from splinesynth.model.surface_problem import make_surface_problem

    corners4 = [[0.0, -3.0, 2.0], [10.0, -3.0, 2.0], [10.0, 3.0, 2.0], [0.0, 3.0, 2.0]]
    surface = {"corners": corners4, "control_points_u": 3, "control_points_v": 3, "order_u": 3, "order_v": 3}
    surface |= {"samples_u": 5, "samples_v": 5}
    return make_surface_problem([box], {"surface": surface, "anneal": settings["anneal"]}, where="warm-up")


@dataclass(frozen=True)
class WarmUp:
    """The kernels made ready before a run: the seconds it took, and whether they were compiled
    (a first run) or only loaded from numba's cache (~1 s, which a run's search time would hold)."""

    seconds: float
    compiled: bool


def warm_up(kind: str, notice: TextIO | None = None) -> WarmUp:
    """Make the kernels of ``kind`` ready with the tiny warm-up synthesis, so that neither their
    compile nor their first load from the cache is counted as search time; when some must be
    compiled, print the notice first (on ``notice``, default stderr)."""
    compiled = bool(cold_kernels(kind))
    if compiled:
        print(COMPILE_NOTICE, file=sys.stderr if notice is None else notice, flush=True)
    from splinesynth import synthesize

    start = time.perf_counter()
    for warm in WARM_UPS[kind]:
        synthesize(warm_up_problem(warm))
    return WarmUp(time.perf_counter() - start, compiled)


@contextlib.contextmanager
def synthesis_progress(stream: TextIO | None = None) -> Iterator[None]:
    """A tqdm bar over the anneals of the synthesis run inside the block (``pipeline.progress``
    counts them; the total grows as the search plans route classes and escalation rounds), on
    ``stream`` (default stderr), shown once the run has taken PROGRESS_AFTER seconds and only when
    the stream is a terminal; silent otherwise."""
    from splinesynth.pipeline import progress

    stream = sys.stderr if stream is None else stream
    if not _is_terminal(stream):
        yield
        return
    counts = [0, 0]  # done, planned: written by the search's threads, read by the bar's

    def seen(done: int, planned: int) -> None:
        counts[:] = [done, planned]

    finished = threading.Event()

    def show() -> None:
        if finished.wait(PROGRESS_AFTER):
            return
        from tqdm import tqdm

        with tqdm(total=max(counts[1], 1), desc="synthesis", unit="anneal", file=stream, leave=False) as bar:
            while not finished.wait(PROGRESS_REFRESH):
                done, planned = counts
                if planned != bar.total:
                    bar.total = planned
                bar.update(done - bar.n)
                if planned and done >= planned:
                    bar.set_postfix_str("polish and clearance guarantee", refresh=True)

    thread = threading.Thread(target=show, name="splinesynth-progress", daemon=True)
    with progress.observe(seen):
        thread.start()
        try:
            yield
        finally:
            finished.set()
            thread.join()


def _is_terminal(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


KINDS = {"curve2d": "2D curves", "curve3d": "3D curves", "surface": "surface patches"}


def warm_all(stream: TextIO | None = None) -> None:
    """Compile (or find in the cache) the kernels of every kind of problem, saying which, and keep
    the run log's catalog: the ``make setup`` step, so that a first ``make synth`` neither compiles
    nor imports rerun's Python package."""
    stream = sys.stdout if stream is None else stream
    for kind, what in KINDS.items():
        done = warm_up(kind, notice=stream)
        state = f"compiled in {done.seconds:.1f} s" if done.compiled else "already in numba's cache"
        print(f"kernels for {what}: {state}", file=stream, flush=True)
    keep_run_log_catalog()
    print("run logs: what rerun makes for them kept in the catalog", file=stream, flush=True)


def keep_run_log_catalog() -> None:
    """Write the run log of a warm-up run of every kind (to a temporary folder), so that rerun
    makes the catalog's entries now and they are kept for every later process (io/runlog/catalog.py)."""
    import tempfile
    from pathlib import Path

    from splinesynth import synthesize
    from splinesynth.io.runlog.curve import write_rrd

    with tempfile.TemporaryDirectory() as folder:
        for kind in KINDS:
            write_rrd(synthesize(warm_up_problem(kind)), Path(folder) / f"{kind}.rrd")


if __name__ == "__main__":
    warm_all()
