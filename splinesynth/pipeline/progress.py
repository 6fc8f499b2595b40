"""How far a running synthesis is, for whoever shows it (the command line's bar): the anneals
planned so far and the anneals done. The search reports here as it plans rounds and finishes
anneals; one observer at a time listens, set for the length of a synthesis with :func:`observe`.
The count is shared by the threads of one process, so one synthesis should be observed at once."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterator

Observer = Callable[[int, int], None]  # (anneals done, anneals planned), called from any thread

_lock = threading.Lock()
_observer: Observer | None = None
_done = 0
_planned = 0


@contextlib.contextmanager
def observe(observer: Observer) -> Iterator[None]:
    """Report the anneals of the syntheses run inside the block to ``observer`` (counts from 0)."""
    global _observer, _done, _planned
    with _lock:
        previous, _observer, _done, _planned = _observer, observer, 0, 0
    try:
        yield
    finally:
        with _lock:
            _observer = previous


def planned(count: int) -> None:
    """The search has planned ``count`` more anneals (a round of starts, an escalation step)."""
    _report(0, count)


def anneal_done() -> None:
    """One anneal has finished."""
    _report(1, 0)


def _report(done: int, more: int) -> None:
    global _done, _planned
    with _lock:
        if _observer is None:
            return
        _done += done
        _planned += more
        observer, counts = _observer, (_done, max(_planned, _done))
    observer(*counts)
