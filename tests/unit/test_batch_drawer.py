"""The batch client's drawer (``batch.pool._Drawer``): a background thread at the lowest priority
draws finished designs; the main thread draws the oldest once more than BACKLOG wait, and the rest
at the end; outcomes come out in the order they were handed over, whoever drew them; an
interruption drops what is not drawn yet. The drawing itself is replaced by a recorder."""

from __future__ import annotations

import os
import sys
import threading

import pytest

from splinesynth.batch import pool
from splinesynth.batch.task import Outcome


class Recorder:
    """Stands in for ``finish`` and ``warm_up_drawing``: the warm-up waits until ``go`` is set (so
    the background thread takes nothing before), each drawing notes its thread and priority."""

    def __init__(self) -> None:
        self.go = threading.Event()
        self.drawn: list[tuple[int, str, int]] = []  # (design, thread, nice)

    def warm_up(self, formats) -> None:
        self.go.wait(10)

    def finish(self, task, outcome: Outcome) -> Outcome:
        tid = threading.get_native_id()
        nice = os.getpriority(os.PRIO_PROCESS, tid) if sys.platform.startswith("linux") else 0
        self.drawn.append((task, threading.current_thread().name, nice))
        return Outcome({"path": task, "drawn": True})


@pytest.fixture
def recorder(monkeypatch):
    rec = Recorder()
    monkeypatch.setattr(pool, "finish", rec.finish)
    monkeypatch.setattr(pool, "warm_up_drawing", rec.warm_up)
    yield rec
    rec.go.set()


def outcome(i: int) -> Outcome:
    return Outcome({"path": i}, result=object())


def test_beyond_the_backlog_the_main_thread_draws_the_oldest_and_order_is_kept(recorder):
    drawer = pool._Drawer(("png",))
    count = pool.BACKLOG + 4
    for i in range(count):
        drawer.submit(i, outcome(i))  # the task is only passed through: an int names it
    drawer.catch_up()
    assert [(d, name) for d, name, _ in recorder.drawn] == [(i, "MainThread") for i in range(4)]
    assert [o.row["path"] for o in drawer.finished()] == [0, 1, 2, 3]
    recorder.go.set()
    rest = list(drawer.finished(wait_all=True))
    assert [o.row["path"] for o in rest] == list(range(4, count)) and all(o.row["drawn"] for o in rest)
    assert sorted(d for d, _, _ in recorder.drawn) == list(range(count))  # each drawn once
    drawer.close()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="a thread's own nice value is Linux's")
def test_the_background_thread_draws_at_the_lowest_priority(recorder):
    own = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    drawer = pool._Drawer(("png",))
    recorder.go.set()
    drawer.submit(0, outcome(0))
    for _ in range(500):  # the background thread takes it (the main thread draws only beyond the backlog)
        if recorder.drawn:
            break
        threading.Event().wait(0.01)
    (drawn,) = drawer.finished(wait_all=True)
    assert drawn.row == {"path": 0, "drawn": True}
    assert [(name, nice) for _, name, nice in recorder.drawn] == [("splinesynth-batch-draw", 19)]
    assert os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) == own  # the command's priority kept
    drawer.close()


def test_an_interruption_drops_what_is_not_drawn(recorder):
    drawer = pool._Drawer(("png",))
    for i in range(3):
        drawer.submit(i, outcome(i))
    drawer.close()
    recorder.go.set()
    threading.Event().wait(0.2)  # time for the background thread to take one, were any left
    assert recorder.drawn == []
    assert list(drawer.finished()) == []
