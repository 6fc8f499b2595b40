"""Batch tasks on local worker processes: a ``ProcessPoolExecutor`` whose workers start by spawning
(numba and fork do not mix well), run a design's restarts on their share of the cores (cores //
jobs threads, $SPLINESYNTH_THREADS), warm up once, ignore Ctrl-C (the client handles it), and report
each task's start (pid, time) on a queue. That report is what makes a per-design timeout real: the
client kills the worker that overran, which breaks the pool; the pool is rebuilt and the designs
that were cut short are run again. A worker that dies on its own is handled the same way; the
designs it may have been running are then re-run one at a time, so the one that kills its worker
is known and fails alone ("worker process died").

With at most CLIENT_DRAWS_UP_TO workers, the previews and run logs (``task.CLIENT_FORMATS``) are
drawn in the client from the results the workers send back (``_Drawer``), in the order they come:
the drawing's imports and caches are then paid once for the batch, not in every worker, and it
takes the cores the workers leave: a thread at the lowest priority draws while a core would idle
(beside the last long design), so that the workers' designs come first; once more than BACKLOG
designs wait, the client's main thread draws the oldest too, at the command's priority, so the
drawing keeps pace with busy workers (~50 ms a small design's preview and log, against the ~0.3 s
or more it takes to run); at the end both draw what is left, before the workers exit (their exit
takes both cores for ~0.3 s).
More workers draw their own, as a Dask cluster's always do.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Generator, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import suppress

from splinesynth.batch.task import CLIENT_FORMATS, Outcome, Task, failed, finish, run_design, warm_up
from splinesynth.errors import SynthError
from splinesynth.io.runlog.process import warm_up_drawing

START_METHOD = "spawn"
POLL = 0.1  # seconds between checks of the timeouts while no design finishes
AHEAD = 2  # tasks handed to the pool per worker: one running, one waiting
CLIENT_DRAWS_UP_TO = 2  # workers: up to this many, the client draws the previews and run logs (module notes)
BACKLOG = 8  # designs waiting to be drawn beyond which the client's main thread draws too (module notes)

_events = None  # in a worker: the queue to report (kind, pid, task index, time) on


def _init_worker(events, formats: tuple[str, ...], threads: int) -> None:
    global _events
    from splinesynth.pipeline.search import THREADS_ENV  # here, not at the top: the client need not load the kernels

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ[THREADS_ENV] = str(threads)  # the restarts' threads: the cores are shared by the workers
    _events = events
    warm_up(formats)
    events.put(("ready", os.getpid(), -1, time.time()))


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


class _Job:
    """A finished design handed to the drawer; ``drawn``: its outcome once drawn (``done`` set)."""

    def __init__(self, task: Task, outcome: Outcome) -> None:
        self.task, self.outcome = task, outcome
        self.drawn: Outcome | None = None
        self.done = threading.Event()

    def draw(self) -> None:
        try:
            self.drawn = finish(self.task, self.outcome)
        except Exception as exc:  # noqa: BLE001 -- finish() catches the writers' errors; this is a bug's
            self.drawn = failed(self.task, f"{type(exc).__name__}: {exc}")
        self.done.set()


def _lowest_priority() -> None:
    """Linux: this thread runs only when a core would idle (nice 19; a thread's own nice value)."""
    if sys.platform.startswith("linux"):
        with suppress(OSError):
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)


class _Drawer:
    """The client's drawing of finished designs' deferred formats (module notes): a background
    thread at the lowest priority, and the main thread when more than BACKLOG wait or at the end."""

    def __init__(self, formats: tuple[str, ...]) -> None:
        self.formats = formats
        self.handed: deque[_Job] = deque()  # in the order handed over, until yielded
        self.waiting: deque[_Job] = deque()  # not taken by a thread yet
        self.turn = threading.Condition()
        self.closed = False
        threading.Thread(target=self._background, name="splinesynth-batch-draw", daemon=True).start()

    def _background(self) -> None:
        _lowest_priority()
        warm_up_drawing(self.formats)  # its imports while the workers start
        while (job := self._take(wait=True)) is not None:
            job.draw()

    def _take(self, wait: bool = False, beyond: int = 0) -> _Job | None:
        """The oldest job not taken yet, when more than ``beyond`` wait (``wait``: until one does)."""
        with self.turn:
            while wait and not self.waiting and not self.closed:
                self.turn.wait()
            return self.waiting.popleft() if len(self.waiting) > beyond and not self.closed else None

    def submit(self, task: Task, outcome: Outcome) -> None:
        job = _Job(task, outcome)
        with self.turn:
            self.handed.append(job)
            self.waiting.append(job)
            self.turn.notify()

    def catch_up(self) -> None:
        """Draw here (the main thread) while more than BACKLOG designs wait."""
        while (job := self._take(beyond=BACKLOG)) is not None:
            job.draw()

    def finished(self, wait_all: bool = False) -> Iterator[Outcome]:
        """The outcomes drawn so far, in the order they were handed over (all of them: ``wait_all``,
        drawing here what the background thread has not taken)."""
        while self.handed:
            if not self.handed[0].done.is_set():
                if not wait_all:
                    return
                while (job := self._take()) is not None:
                    job.draw()
                self.handed[0].done.wait()
            job = self.handed.popleft()
            assert job.drawn is not None  # set before done
            yield job.drawn

    def close(self) -> None:
        """Drop what is not drawn yet (an interruption): the thread finishes its current design only."""
        with self.turn:
            self.closed = True
            self.waiting.clear()
            self.turn.notify_all()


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
            drawer.catch_up()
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
