"""Write the run log from a second process that starts with the command, so its imports (rerun's
bindings and pyarrow, ~85 ms of CPU; and ``import rerun``, 0.3-0.9 s, when the catalog of
``catalog.py`` is not kept yet) happen on the other core while this process reads the drawing and
anneals; at the end only the result crosses over (pickled) and the ~17 ms write remains.

A second such process writes the other outputs, a PNG preview above all, at the same time as the
log: its imports leave the command's critical path, and when it is handed the problem first
(:meth:`RunLogWriter.prepare`) it draws the preview's static layer (band, obstacles, grid, initial
polygon) while the search runs, so only the result is painted at the end.

``python -m splinesynth.io.runlog.process PATH [PATH ...]`` imports what the paths' formats need,
reads messages on standard input (each an 8-byte length and a pickled ``(kind, object)``: an
optional ``("problem", Problem)``, then ``("result", Result)`` or, after the problem,
``("result of the problem", Result)`` with ``problem=None``) and writes each PATH: ``.rrd`` with
:func:`splinesynth.io.runlog.curve.write_rrd`, any other extension with
:func:`splinesynth.io.writers.write` (atomic, the input never overwritten). It answers DONE, or
ERROR and the one-line message of a SynthError (a file that could not be written)."""

from __future__ import annotations

import dataclasses
import os
import pickle
import queue
import struct
import subprocess
import sys
import threading
from collections.abc import Collection
from pathlib import Path
from typing import TYPE_CHECKING, Any

from splinesynth.errors import ExportError

DONE = b"DONE"
ERROR = b"ERROR "
LENGTH = struct.Struct("<Q")  # the length before each pickled message

if TYPE_CHECKING:
    from splinesynth.model.problem import Problem
    from splinesynth.model.result import Result


PRIORITY_STEP = 10  # the nice value the writer's work ahead of the result runs at
PER_THREAD_NICE = sys.platform.startswith("linux")  # Linux: a thread's own nice value (the others: the process's)


def _lower_priority() -> None:
    """The writer yields the cores to the run it logs (its import has time to spare): where a
    thread cannot have a nice value of its own, the whole writer process."""
    os.nice(PRIORITY_STEP)


def _lower_this_thread() -> None:
    """Linux: this thread only yields the cores (the imports and the static layers ahead of the
    result), while the writer's main thread, which writes the files once the result is in and
    the command waits for them, keeps the command's priority (a nice 10 process gets a tenth of a
    core beside busy ones)."""
    tid = threading.get_native_id()
    os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + PRIORITY_STEP))


class _WriterProcess:
    """One writer process for ``paths``, started at once; messages are pickled by the caller."""

    def __init__(self, paths: list[Path]) -> None:
        self.paths = paths
        self.process = subprocess.Popen(
            [sys.executable, "-m", __name__, *map(str, paths)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            preexec_fn=None if PER_THREAD_NICE else _lower_priority,
        )

    def message(self, data: bytes, last: bool) -> None:
        assert self.process.stdin is not None  # Popen was given PIPE for all three streams
        self.process.stdin.write(LENGTH.pack(len(data)) + data)
        self.process.stdin.flush()
        if last:
            self.process.stdin.close()

    def wait_done(self) -> None:
        """Return once the writer says DONE (its own exit, rerun's shutdown ~0.1 s, not waited
        for); ExportError with its message otherwise."""
        assert self.process.stdout is not None and self.process.stderr is not None  # PIPEs
        said = self.process.stdout.readline()
        self.process.stdout.close()
        if said.startswith(ERROR):  # a SynthError of the writer: its one line, as if written here
            self.process.stderr.close()
            raise ExportError(said[len(ERROR) :].decode(errors="replace").strip())
        if said.strip() != DONE:
            self.process.wait()
            message = self.process.stderr.read().decode(errors="replace").strip().splitlines()
            self.process.stderr.close()
            first = self.paths[0]
            what = "the run log" if first.suffix.lower() == ".rrd" else "it"
            raise ExportError(f"{first}: cannot write {what} ({message[-1] if message else 'writer failed'})")
        self.process.stderr.close()

    def close(self) -> None:
        """Stop it unless its write completed: SIGTERM lets it remove a half-written temporary
        file; SIGKILL if it does not stop in 5 s."""
        assert self.process.stdin is not None and self.process.stdout is not None  # PIPEs
        if self.process.stdin.closed and self.process.stdout.closed:
            return
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


class RunLogWriter:
    """The writer processes, started at once: the run log in one, the previews (and any other
    ``also`` output, e.g. ``part.png``) in another, so on two cores both are written at the same
    time. :meth:`send` hands them the result, :meth:`write` waits for the files (and sends the
    result first if :meth:`send` was not called)."""

    def __init__(self, path: str | Path, *also: str | Path) -> None:
        self.path = Path(path)
        self.paths = [self.path, *map(Path, also)]
        logs = [p for p in self.paths if p.suffix.lower() == ".rrd"]
        others = [p for p in self.paths if p.suffix.lower() != ".rrd"]
        self.workers: list[_WriterProcess] = []
        self.problem: Problem | None = None  # what prepare() sent: a result of it is sent without it
        try:
            for group in (logs, others):
                if group:
                    self.workers.append(_WriterProcess(group))
        except BaseException:
            self.close()
            raise

    def prepare(self, problem: Problem) -> None:
        """Hand the problem over before the search: the writers make what does not depend on the
        result (the preview's static layer, the run log's obstacle strips) while this process searches."""
        self._message("problem", problem, last=False)
        self.problem = problem

    def send(self, result: Result) -> None:
        """Hand the result over; the writers work while this process writes its other outputs. A
        result of the prepared problem goes without it (the writers put theirs back): less to
        pickle here, and the writers know the problem is the one they prepared for."""
        if self.problem is not None and result.problem is self.problem:
            bare = dataclasses.replace(result, problem=None)  # type: ignore[arg-type]  # put back by the writer
            self._message("result of the problem", bare, last=True)
        else:
            self._message("result", result, last=True)

    def _message(self, kind: str, value: object, last: bool) -> None:
        try:
            data = pickle.dumps((kind, value), protocol=pickle.HIGHEST_PROTOCOL)  # once, for every writer
            for worker in self.workers:
                worker.message(data, last)
        except BaseException:
            self.close()
            raise

    def write(self, result: Result | None = None) -> Path:
        """Send the result (unless :meth:`send` did); return once every file is complete
        (ExportError for the first that could not be)."""
        if result is not None:
            self.send(result)
        try:
            for worker in self.workers:
                worker.wait_done()
        except BaseException:
            self.close()
            raise
        return self.path

    def close(self) -> None:
        """Stop the writers without their files (an error or an interruption before the result);
        after a completed write each is left to exit by itself."""
        for worker in self.workers:
            worker.close()

    def __enter__(self) -> RunLogWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _stop(signum, frame) -> None:
    raise KeyboardInterrupt  # unwinds through atomic_path, which removes its temporary file


def warm_up_preview() -> None:
    """Import the preview's modules and draw a tiny picture with text (the font loaded): the
    first preview then costs what any later one does; and keep freed memory for the pictures to come."""
    import splinesynth.io.png  # noqa: F401
    import splinesynth.io.preview  # noqa: F401
    from splinesynth.io.raster import Canvas, keep_freed_memory

    keep_freed_memory()

    canvas = Canvas(8, 8)
    canvas.text(0, 0, "warm-up", 8.0, (0, 0, 0))
    canvas.pixels()


def warm_up_drawing(formats: Collection[str]) -> None:
    """Pay now what a process's first run log and preview (``formats``: "rrd", "png") would: rerun's
    imports, the preview's imports and font."""
    if "rrd" in formats:
        from splinesynth.io.runlog.curve import warm_up_imports

        warm_up_imports()
    if "png" in formats:
        warm_up_preview()


def _read_messages(stream, into: queue.Queue) -> None:
    """Put each length-prefixed message of ``stream`` on ``into`` as bytes, then None at the end
    (a thread: the sender never waits for the writer's drawing to read its pipe)."""
    while len(head := stream.read(LENGTH.size)) == LENGTH.size:
        into.put(stream.read(LENGTH.unpack(head)[0]))
    into.put(None)


def _receive(messages: queue.Queue) -> tuple[str, Any]:
    data = messages.get()
    if data is None:
        raise EOFError("the command ended before it sent the result")
    return pickle.loads(data)


def _ahead(suffixes: set[str], messages: queue.Queue, done: list) -> None:
    """The work before the result, at a lower priority: the slow imports, then the first message
    and, when it is the problem, the static layers drawn from it (``done``: that message, or the
    exception that stopped it)."""
    try:
        if PER_THREAD_NICE:
            _lower_this_thread()
        warm_up_drawing({suffix.lstrip(".") for suffix in suffixes})  # the slow imports, before the result
        import splinesynth.io.writers  # noqa: F401

        kind, value = _receive(messages)
        if kind == "problem":
            from splinesynth.io.preview import prepare
            from splinesynth.io.runlog.curve import prepare_static

            try:  # the static layers, while the search runs
                if ".png" in suffixes:
                    prepare(value)
                if ".rrd" in suffixes:
                    prepare_static(value)
            except Exception:  # noqa: BLE001  -- drawing ahead is an optimization: the files are then made whole
                pass
        done.append((kind, value))
    except BaseException as exc:  # noqa: BLE001 -- raised again in the main thread
        done.append(exc)


def main(argv: list[str]) -> int:
    import signal

    signal.signal(signal.SIGTERM, _stop)
    messages: queue.Queue = queue.Queue()
    threading.Thread(target=_read_messages, args=(sys.stdin.buffer, messages), daemon=True).start()
    paths = [Path(p) for p in argv]
    done: list = []
    ahead = threading.Thread(target=_ahead, args=({p.suffix.lower() for p in paths}, messages, done), daemon=True)
    ahead.start()
    ahead.join()
    if isinstance(done[0], BaseException):
        raise done[0]

    from splinesynth.errors import SynthError
    from splinesynth.io.runlog.curve import write_rrd
    from splinesynth.io.writers import write

    kind, result = done[0]
    problem = None
    if kind == "problem":
        problem = result
        kind, result = _receive(messages)
    if kind == "result of the problem":  # the very object prepared for: its static layers fit as they are
        result = dataclasses.replace(result, problem=problem)
    try:
        for path in paths:
            if path.suffix.lower() == ".rrd":
                write_rrd(result, path)
            else:
                write(result, path)
    except SynthError as exc:
        sys.stdout.buffer.write(ERROR + " ".join(str(exc).split()).encode() + b"\n")
        sys.stdout.buffer.flush()
        return 1
    sys.stdout.buffer.write(DONE + b"\n")
    sys.stdout.buffer.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
