"""Write the run log from a second process that starts with the command, so ``import rerun``
(0.3-0.9 s) happens on the other core while this process reads the drawing and anneals; at the
end only the result crosses over (pickled) and the ~20 ms write remains.

``python -m splinesynth.io.runlog.process PATH`` reads a pickled Result on standard input and
writes PATH with :func:`splinesynth.io.runlog.curve.write_rrd`."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from splinesynth.errors import ExportError

DONE = b"DONE"

if TYPE_CHECKING:
    from splinesynth.model.result import Result


def _lower_priority() -> None:
    """The writer yields the cores to the run it logs (its import has time to spare)."""
    os.nice(10)


class RunLogWriter:
    """The writer process, started at once; :meth:`send` hands it the result, :meth:`write` waits
    for the file (and sends the result first if :meth:`send` was not called)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.process = subprocess.Popen(
            [sys.executable, "-m", __name__, str(self.path)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            preexec_fn=_lower_priority,
        )

    def send(self, result: Result) -> None:
        """Hand the result over; the writer works while this process writes its other outputs."""
        try:
            self.process.stdin.write(pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL))
            self.process.stdin.close()
        except BaseException:
            self.close()
            raise

    def write(self, result: Result | None = None) -> Path:
        """Send the result (unless :meth:`send` did); return once the .rrd is complete
        (ExportError if it could not be). The writer says DONE when the file is in place; its own
        exit (rerun's shutdown, ~0.1 s) is not waited for."""
        if result is not None:
            self.send(result)
        try:
            said = self.process.stdout.readline()
        except BaseException:
            self.close()
            raise
        self.process.stdout.close()
        if said.strip() != DONE:
            self.process.wait()
            message = self.process.stderr.read().decode(errors="replace").strip().splitlines()
            self.process.stderr.close()
            raise ExportError(f"{self.path}: cannot write the run log ({message[-1] if message else 'writer failed'})")
        self.process.stderr.close()
        return self.path

    def close(self) -> None:
        """Stop the writer without a log (an error or an interruption before the result): SIGTERM
        lets it remove a half-written temporary file; SIGKILL if it does not stop in 5 s. After a
        completed write the writer is left to exit by itself."""
        if self.process.stdin.closed and self.process.stdout.closed:
            return
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()

    def __enter__(self) -> RunLogWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _stop(signum, frame) -> None:
    raise KeyboardInterrupt  # unwinds through atomic_path, which removes its temporary file


def main(argv: list[str]) -> int:
    import signal

    signal.signal(signal.SIGTERM, _stop)
    import rerun  # noqa: F401  -- the slow import, done before the result arrives

    from splinesynth.io.runlog.curve import write_rrd

    result = pickle.loads(sys.stdin.buffer.read())
    write_rrd(result, argv[0])
    sys.stdout.buffer.write(DONE + b"\n")
    sys.stdout.buffer.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
