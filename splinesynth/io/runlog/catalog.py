"""What rerun's Python package makes for a run log, kept so that writing one needs only the native
bindings (:mod:`.native`): component descriptors with their arrow types, batches of constant
fields (colours, radii, series names) and blueprints as the log calls rerun makes of them.

Each entry is made by rerun the first time a process asks for it (``import rerun``: ~0.45 s of
CPU) and kept in a cache file beside this module, in its ``__pycache__`` (as Python keeps compiled
modules and numba its kernels), or where that is not writable in the user's cache folder
(``$XDG_CACHE_HOME/splinesynth``, default ``~/.cache/splinesynth``); the file is named by rerun's
and pyarrow's versions and a digest of splinesynth's version and this folder's source, so any
change to the writer or an upgrade of rerun starts a new one (the older ones of the same rerun
and pyarrow in ``__pycache__`` are removed when it is written), and a later process loads the
entries in a millisecond or two. ``make setup`` fills it; with neither folder writable the
entries are kept for the process only.

The file is a pickle of plain values (tuples, lists, dicts, strings, numbers) in which Arrow
arrays and types are kept in Arrow's own IPC format (pickling them loses the nullability of nested
fields, pyarrow 26, which rerun records in the file); it is read back without any class lookup,
so a damaged or foreign file is only ever ignored, never run."""

from __future__ import annotations

import hashlib
import io
import os
import pickle
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent

_lock = threading.RLock()
_entries: dict[tuple, Any] | None = None  # loaded on first use
_unsaved = False
_file: Path | None = None  # None: the default places (cache_files()); set by tests


def cache_files() -> list[Path]:
    """Where the cache file of this rerun, this pyarrow and this writer's source may be, in the
    order they are tried: beside this module, then the user's cache folder."""
    import pyarrow as pa

    from splinesynth.io.runlog.native import rerun_version

    if _file is not None:
        return [_file]
    from splinesynth._version import __version__

    digest = hashlib.blake2b(digest_size=8)
    digest.update(__version__.encode())  # for an install without the sources to digest
    for source in sorted(HERE.glob("*.py")):
        digest.update(source.name.encode() + b"\0" + source.read_bytes())
    name = f"rerun-catalog-{rerun_version()}-pyarrow{pa.__version__}-{digest.hexdigest()}.pickle"
    user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "splinesynth"
    return [HERE / "__pycache__" / name, user / name]


class _Pickler(pickle.Pickler):
    """Arrow arrays and types as their IPC bytes (a one-column stream, a one-field schema)."""

    def persistent_id(self, obj: Any) -> Any:
        import pyarrow as pa

        if isinstance(obj, pa.Array):
            sink = pa.BufferOutputStream()
            batch = pa.record_batch([obj], names=["array"])
            with pa.ipc.new_stream(sink, batch.schema) as writer:
                writer.write_batch(batch)
            return ("array", sink.getvalue().to_pybytes())
        if isinstance(obj, pa.DataType):
            return ("type", pa.schema([pa.field("type", obj)]).serialize().to_pybytes())
        return None


class _Unpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        raise pickle.UnpicklingError(f"the catalog holds plain values only, not {module}.{name}")

    def persistent_load(self, pid: Any) -> Any:
        import pyarrow as pa

        kind, data = pid
        if kind == "array":
            return pa.ipc.open_stream(pa.py_buffer(data)).read_next_batch().column(0)
        if kind == "type":
            return pa.ipc.read_schema(pa.py_buffer(data)).field(0).type
        raise pickle.UnpicklingError(f"unknown persistent id {kind!r}")


def dumps(entries: dict[tuple, Any]) -> bytes:
    out = io.BytesIO()
    _Pickler(out, protocol=pickle.HIGHEST_PROTOCOL).dump(entries)
    return out.getvalue()


def loads(data: bytes) -> dict[tuple, Any]:
    entries = _Unpickler(io.BytesIO(data)).load()
    return entries if isinstance(entries, dict) else {}


def _load() -> dict[tuple, Any]:
    for path in cache_files():
        try:
            return loads(path.read_bytes())
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError, TypeError, ValueError):
            continue  # none yet, or unreadable: the next place, else made again
    return {}


def entry(key: tuple, make: Callable[[], Any]) -> Any:
    """The entry ``key``, made by ``make()`` (which may import rerun) when no process kept it yet."""
    global _entries, _unsaved
    with _lock:
        if _entries is None:
            _entries = _load()
        if key not in _entries:
            _entries[key] = make()
            _unsaved = True
        return _entries[key]


def save() -> None:
    """Keep the entries made in this process for the next ones, in the first place that takes
    them (written atomically; nothing when nothing is new or no place is writable)."""
    global _unsaved
    with _lock:
        if not _unsaved or _entries is None:
            return
        data = dumps(_entries)
        for path in cache_files():
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}")
                try:
                    tmp.write_bytes(data)
                    os.replace(tmp, path)
                finally:
                    tmp.unlink(missing_ok=True)
            except OSError:
                continue
            _unsaved = False
            if path.parent == HERE / "__pycache__":
                _prune(path)
            return


def _prune(kept: Path) -> None:
    """Remove the catalogs of earlier sources beside ``kept`` in this package's own
    ``__pycache__`` (each change to the writer left one there, ~0.1 MB): those of the same rerun
    and pyarrow only, as environments with other versions may share this source tree (an
    editable install). The user's cache folder, which several installs may share, is left alone."""
    versions = kept.name.rsplit("-", 1)[0]  # rerun-catalog-<rerun>-pyarrow<version>
    for old in kept.parent.glob(f"{versions}-*.pickle"):
        if old != kept:
            try:
                old.unlink()
            except OSError:
                pass  # another process's, or not ours to remove: it only takes room


def use(path: Path | None, entries: dict[tuple, Any] | None = None) -> None:
    """Use the cache file ``path`` (None: the default) with ``entries`` in memory (None: load it
    on first use): a new process's state, for tests."""
    global _entries, _unsaved, _file
    with _lock:
        _file, _entries, _unsaved = path, entries, False
