"""Batch tasks on an existing Dask distributed cluster (the optional extra ``splinesynth[dask]``).

The same task function as the local pool runs on the workers: each task ships the design's bytes
and returns the row and the output files' bytes, so the workers need splinesynth installed but no
file system shared with the client. Every worker warms up once when the client connects (numba
cache, writers). A design that overruns ``timeout`` fails with "timeout after S s" and its worker
is restarted by its nanny, which really stops the run; other tasks on that worker are rescheduled
by Dask. With a timeout, no more tasks are in flight than the cluster has threads, so a task's
clock starts when it starts.
"""

from __future__ import annotations

import queue
import time
from collections.abc import Generator, Iterable

from splinesynth.batch.task import Outcome, Task, failed, run_design, warm_up
from splinesynth.errors import InputError, SynthError

POLL = 0.1
CONNECT_TIMEOUT = 10.0  # seconds


def connect(address: str, formats: tuple[str, ...]):
    """A ``distributed.Client`` for the scheduler at ``address``, its workers warmed up.
    InputError when Dask is not installed or the scheduler does not answer; SynthError when the
    workers cannot run splinesynth (not installed there, another version without a module)."""
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler needs Dask distributed: pip install 'splinesynth[dask]'") from None
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"cannot connect to the Dask scheduler at {address} ({exc})") from None
    try:
        client.run(warm_up, formats)
    except Exception as exc:
        client.close()
        raise SynthError(
            f"the Dask workers at {address} cannot run splinesynth ({type(exc).__name__}: "
            f"{exc}); install the same splinesynth[dask] on every worker"
        ) from None
    return client


def _worker_of(client, key: str) -> str | None:
    for worker, keys in client.processing().items():
        if key in keys:
            return worker
    return None


def run_dask(
    tasks: Iterable[Task], client, formats: tuple[str, ...], timeout: float | None = None
) -> Generator[Outcome, None, None]:
    """Run ``tasks`` on the cluster of ``client`` (see :func:`connect`; closed at the end); yield
    each outcome as it finishes."""
    pending: dict = {}  # future -> (task, submitted at)
    finished: queue.Queue = queue.Queue()  # futures as they finish (done callbacks run in a thread)
    try:
        threads = max(1, sum(client.nthreads().values()))
        limit = threads if timeout is not None else 2 * threads
        source = iter(tasks)
        exhausted = False
        while pending or not exhausted:
            while not exhausted and len(pending) < limit:
                task = next(source, None)
                if task is None:
                    exhausted = True
                    break
                future = client.submit(run_design, task, pure=False)
                pending[future] = (task, time.monotonic())
                future.add_done_callback(finished.put)
            if not pending:
                break
            try:
                done = [finished.get(timeout=POLL)]
            except queue.Empty:
                done = []
            while not finished.empty():
                done.append(finished.get_nowait())
            for future in done:
                if future not in pending:  # cancelled after a timeout
                    continue
                task, _ = pending.pop(future)
                try:
                    yield future.result()
                except Exception as exc:  # noqa: BLE001 -- e.g. KilledWorker: the row says so
                    yield failed(task, f"{type(exc).__name__}: {exc}")
            if timeout is None:
                continue
            now = time.monotonic()
            for future, (task, t0) in list(pending.items()):
                if now - t0 > timeout:
                    worker = _worker_of(client, future.key)
                    del pending[future]
                    future.cancel()
                    if worker is not None:
                        client.restart_workers([worker], raise_for_error=False)
                        client.run(warm_up, formats, on_error="ignore")
                    yield failed(task, f"timeout after {timeout:g} s", timeout)
                    for other in pending:  # the restart delayed them: start their clocks again
                        pending[other] = (pending[other][0], time.monotonic())
    finally:
        if pending:
            client.cancel(list(pending))
        client.close()
