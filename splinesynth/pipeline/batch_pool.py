"""Batch tasks on local worker processes: a ``ProcessPoolExecutor`` whose workers start by spawning
(numba and fork do not mix well), warm up once, ignore Ctrl-C (the client handles it), and report
each task's start (pid, time) on a queue. That report is what makes a per-design timeout real: the
client kills the worker that overran, which breaks the pool; the pool is rebuilt and the designs
that were cut short are run again. A worker that dies on its own is handled the same way; the
designs it may have been running are then re-run one at a time, so the one that kills its worker
is known and fails alone ("worker process died").
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import suppress
from typing import Iterable, Iterator

from ..errors import SynthError
from .batch_task import Outcome, Task, failed, run_design, warm_up

START_METHOD = "spawn"
POLL = 0.1  # seconds between checks of the timeouts while no design finishes
AHEAD = 2  # tasks handed to the pool per worker: one running, one waiting

_events = None  # in a worker: the queue to report (kind, pid, task index, time) on


def _init_worker(events, formats: tuple[str, ...]) -> None:
    global _events
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _events = events
    warm_up(formats)
    events.put(("ready", os.getpid(), -1, time.time()))


def _run_reporting(task: Task) -> Outcome:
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
        self.pool = ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_init_worker,
                                        initargs=(self.events, formats))
        self.pids: set[int] = set()
        self.running: dict[int, tuple[int, float]] = {}
        self.futures: dict[Future, Task] = {}

    def submit(self, task: Task) -> None:
        self.futures[self.pool.submit(_run_reporting, task)] = task

    def drain(self) -> None:
        while not self.events.empty():
            kind, pid, index, t0 = self.events.get()
            self.pids.add(pid)
            if kind == "start":
                self.running[index] = (pid, t0)

    def close(self, kill: bool) -> None:
        """Shut the pool down; ``kill``: stop its workers now (interrupt, timeout, crash)."""
        self.pool.shutdown(wait=not kill, cancel_futures=True)
        if kill:
            self.drain()
            for pid in self.pids:
                _kill(pid)
            self.pool.shutdown(wait=True)


def run_local(tasks: Iterable[Task], jobs: int, formats: tuple[str, ...],
              timeout: float | None = None) -> Iterator[Outcome]:
    """Run ``tasks`` on ``jobs`` worker processes; yield each outcome as it finishes."""
    source = iter(tasks)
    retry: list[Task] = []  # cut short by another design's timeout: run again
    suspects: list[Task] = []  # running when a worker died: run again one at a time
    exhausted = False
    while retry or suspects or not exhausted:
        alone = bool(suspects)
        gen = _Generation(1 if alone else jobs, formats)
        clean = False
        try:
            while True:
                while len(gen.futures) < (1 if alone else jobs * AHEAD):
                    if alone:
                        if not suspects or gen.futures:
                            break
                        gen.submit(suspects.pop(0))
                    elif retry:
                        gen.submit(retry.pop(0))
                    elif not exhausted:
                        task = next(source, None)
                        if task is None:
                            exhausted = True
                            break
                        gen.submit(task)
                    else:
                        break
                if not gen.futures:
                    clean = True
                    break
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
                    gen.running.pop(task.index, None)
                    yield outcome
                if broken:
                    gen.drain()
                    cut = list(gen.futures.values())
                    started = [t for t in cut if t.index in gen.running]
                    if not started:
                        raise SynthError("the batch's worker processes could not start (see the error above)")
                    waiting = [t for t in cut if t.index not in gen.running]
                    if alone:
                        yield failed(started[0], "worker process died")
                        suspects[:0] = waiting
                    else:
                        suspects += started
                        retry[:0] = waiting
                    break
                overdue = [t for t in gen.futures.values() if timeout is not None and t.index in gen.running
                           and time.time() - gen.running[t.index][1] > timeout]
                if overdue:
                    for task in overdue:
                        _kill(gen.running[task.index][0])
                        yield failed(task, f"timeout after {timeout:g} s", timeout)
                    late = {t.index for t in overdue}
                    (suspects if alone else retry)[:0] = [t for t in gen.futures.values() if t.index not in late]
                    break
        finally:
            gen.close(kill=not clean)
