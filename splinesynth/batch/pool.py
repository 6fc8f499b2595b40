"""Batch tasks on local worker processes: a ``ProcessPoolExecutor`` whose workers start by spawning
(numba and fork do not mix well), run a design's restarts on their share of the cores (cores //
jobs threads, $SPLINESYNTH_THREADS), warm up once, ignore Ctrl-C (the client handles it), and report
each task's start (pid, time) on a queue. That report is what makes a per-design timeout real: the
client kills the worker that overran, which breaks the pool; the pool is rebuilt and the designs
that were cut short are run again. A worker that dies on its own is handled the same way; the
designs it may have been running are then re-run one at a time, so the one that kills its worker
is known and fails alone ("worker process died").

With at most CLIENT_DRAWS_UP_TO workers, the previews and run logs (``task.CLIENT_FORMATS``) are
drawn by a thread of the client from the results the workers send back, one design after another
while the workers run the next ones: the drawing's imports and caches are then paid once for the
batch, not in every worker, and one thread keeps pace with two workers (~21 ms of CPU to draw a
small design's preview and log in a warm process, ~27 ms beside two busy workers, against the
~0.1 s or more it takes to run). What is left to draw when
the last design is in is drawn before the workers are shut down, and a worker ends without the
interpreter's teardown (``_exit_at_once``): both would take the cores for ~0.3 s at every
batch's end. (Drawing only while a core is free, or at a lower priority, measured no better on
data/designs and worse on big drawings: the drawing then piles up for the end, and a thread at a
lower priority holds the GIL while the busy cores keep it waiting.)
More workers draw their own, as a Dask cluster's always do; a local one then keeps freed memory
for its pictures (``raster.keep_freed_memory``), a Dask worker is left alone (Dask watches its memory).
"""

from __future__ import annotations

import atexit
import dataclasses
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Generator, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, ThreadPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import suppress

from splinesynth.batch.task import CLIENT_FORMATS, Outcome, Task, failed, finish, run_design, warm_up
from splinesynth.errors import SynthError
from splinesynth.io.runlog.process import warm_up_drawing

START_METHOD = "spawn"
POLL = 0.1  # seconds between checks of the timeouts while no design finishes
AHEAD = 2  # tasks handed to the pool per worker: one running, one waiting
CLIENT_DRAWS_UP_TO = 2  # workers: up to this many, the client draws the previews and run logs (module notes)

_events = None  # in a worker: the queue to report (kind, pid, task index, time) on


def _init_worker(events, formats: tuple[str, ...], threads: int) -> None:
    global _events
    from splinesynth.pipeline.search import THREADS_ENV  # here, not at the top: the client need not load the kernels

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ[THREADS_ENV] = str(threads)  # the restarts' threads: the cores are shared by the workers
    atexit.register(_exit_at_once)
    _events = events
    if "png" in formats:  # a worker that draws its own previews (more than CLIENT_DRAWS_UP_TO workers)
        from splinesynth.io.raster import keep_freed_memory

        keep_freed_memory()  # as the client's drawing thread does: ~10.5 ms a preview instead of ~15
    warm_up(formats)
    events.put(("ready", os.getpid(), -1, time.time()))


def _exit_at_once() -> None:
    """A worker ends without the interpreter's teardown (~0.3 s of CPU with numba and the writers
    loaded, which the end of every batch waited for): by then it has sent all it had (the pool's
    queues are flushed before the exit handlers run) and it holds no files."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def _run_reporting(task: Task) -> Outcome:
    assert _events is not None  # set by _init_worker, which every worker runs first
    _events.put(("start", os.getpid(), task.index, time.time()))
    return run_design(task)


def _kill(pid: int) -> None:
    with suppress(ProcessLookupError, PermissionError):
        os.kill(pid, signal.SIGTERM)


class _Generation:
    """One pool and what is known about its workers (pids) and running tasks (index -> pid, t0)."""

    def __init__(self, jobs: int, formats: tuple[str, ...]) -> None:
        ctx = multiprocessing.get_context(START_METHOD)
        self.events = ctx.SimpleQueue()
        threads = max(1, (os.cpu_count() or 1) // jobs)
        self.pool = ProcessPoolExecutor(
            jobs, mp_context=ctx, initializer=_init_worker, initargs=(self.events, formats, threads)
        )
        self.pids: set[int] = set()
        self.running: dict[int, tuple[int, float]] = {}
        self.futures: dict[Future, Task] = {}
        self.clean = False  # every task done: the workers may exit on their own

    def submit(self, task: Task) -> None:
        self.futures[self.pool.submit(_run_reporting, task)] = task

    def drain(self) -> None:
        while not self.events.empty():
            kind, pid, index, t0 = self.events.get()
            self.pids.add(pid)
            if kind == "start":
                self.running[index] = (pid, t0)

    def close(self, kill: bool) -> None:
        """Shut the pool down; ``kill``: stop its workers first (interrupt, timeout, crash), so
        the shutdown finds them dead and joins them at once."""
        if kill:
            self.drain()
            for pid in self.pids:
                _kill(pid)
        self.pool.shutdown(wait=True, cancel_futures=kill)


class _Drawer:
    """The client's drawing thread: the deferred formats of finished designs, in turn (FIFO)."""

    def __init__(self, formats: tuple[str, ...]) -> None:
        self.threads = ThreadPoolExecutor(1, thread_name_prefix="splinesynth-batch-draw")
        self.threads.submit(warm_up_drawing, formats)  # its imports while the workers start
        self.pending: list[tuple[Future, Task]] = []

    def submit(self, task: Task, outcome: Outcome) -> None:
        self.pending.append((self.threads.submit(finish, task, outcome), task))

    def finished(self, wait_all: bool = False) -> Iterator[Outcome]:
        """The outcomes drawn so far, in the order they were handed over (all of them: ``wait_all``)."""
        while self.pending and (wait_all or self.pending[0][0].done()):
            future, task = self.pending.pop(0)
            try:
                yield future.result()
            except Exception as exc:  # noqa: BLE001 -- finish() catches the writers' errors; this is a bug's
                yield failed(task, f"{type(exc).__name__}: {exc}")

    def close(self) -> None:
        """Drop what is not drawn yet (an interruption): the thread finishes its current design only."""
        self.threads.shutdown(wait=False, cancel_futures=True)


class _Backlog:
    """The tasks still to run: fresh ones (read lazily), ones cut short by another design's
    timeout or crash (run again first), and suspects of a crash (run again one at a time)."""

    def __init__(self, tasks: Iterable[Task]) -> None:
        self.source = iter(tasks)
        self.retry: list[Task] = []
        self.suspects: list[Task] = []
        self.exhausted = False

    def done(self) -> bool:
        return self.exhausted and not self.retry and not self.suspects

    def take(self, alone: bool) -> Task | None:
        if alone:
            return self.suspects.pop(0) if self.suspects else None
        if self.retry:
            return self.retry.pop(0)
        task = None if self.exhausted else next(self.source, None)
        self.exhausted = task is None
        return task


def _run_generation(
    gen: _Generation, backlog: _Backlog, capacity: int, alone: bool, timeout: float | None, drawer: _Drawer | None
) -> Iterator[Outcome]:
    """Feed one pool until the backlog is empty (sets ``gen.clean``), a worker dies or a design
    overruns (the pool is then broken: the caller builds the next one). Outcomes with formats left
    to the client go to ``drawer``, and come out once drawn."""
    while True:
        if drawer is not None:
            yield from drawer.finished()
        while len(gen.futures) < capacity and (task := backlog.take(alone)) is not None:
            gen.submit(task)
        if not gen.futures:
            gen.clean = True
            return
        done, _ = wait(gen.futures, timeout=POLL, return_when=FIRST_COMPLETED)
        gen.drain()
        broken = False
        for future in done:
            task = gen.futures.pop(future)
            try:
                outcome = future.result()
            except BrokenProcessPool:
                gen.futures[future] = task
                broken = True
                continue
            except Exception as exc:  # noqa: BLE001 -- e.g. an outcome that cannot be pickled
                outcome = failed(task, f"{type(exc).__name__}: {exc}")
            gen.running.pop(task.index, None)
            if drawer is not None and outcome.result is not None:
                drawer.submit(task, outcome)
            else:
                yield outcome
        cut = list(gen.futures.values())
        started = [t for t in cut if t.index in gen.running]
        waiting = [t for t in cut if t.index not in gen.running]
        if broken:
            gen.drain()
            if not started:
                raise SynthError("the batch's worker processes could not start (see the error above)")
            if alone:
                yield failed(started[0], "worker process died")
                backlog.suspects[:0] = waiting
            else:
                backlog.suspects += started
                backlog.retry[:0] = waiting
            return
        now = time.time()
        overdue = [t for t in started if timeout is not None and now - gen.running[t.index][1] > timeout]
        if overdue:
            for task in overdue:
                _kill(gen.running[task.index][0])
                yield failed(task, f"timeout after {timeout:g} s", timeout)
            late = {t.index for t in overdue}
            (backlog.suspects if alone else backlog.retry)[:0] = [t for t in cut if t.index not in late]
            return


def run_local(
    tasks: Iterable[Task], jobs: int, formats: tuple[str, ...], timeout: float | None = None
) -> Generator[Outcome, None, None]:
    """Run ``tasks`` on ``jobs`` worker processes; yield each outcome as it finishes (its previews
    and run log drawn in this process with at most CLIENT_DRAWS_UP_TO workers)."""
    deferred = tuple(f for f in formats if f in CLIENT_FORMATS) if jobs <= CLIENT_DRAWS_UP_TO else ()
    drawer = _Drawer(deferred) if deferred else None
    if deferred:
        tasks = (dataclasses.replace(task, deferred=deferred) for task in tasks)
    worker_formats = tuple(f for f in formats if f not in deferred)  # what the workers warm up for
    backlog = _Backlog(tasks)
    try:
        while not backlog.done():
            alone = bool(backlog.suspects)
            gen = _Generation(1 if alone else jobs, worker_formats)
            try:
                yield from _run_generation(gen, backlog, 1 if alone else jobs * AHEAD, alone, timeout, drawer)
                if drawer is not None and backlog.done():  # before the workers' exit takes the cores
                    yield from drawer.finished(wait_all=True)
            finally:
                gen.close(kill=not gen.clean)
    finally:
        if drawer is not None:
            drawer.close()
