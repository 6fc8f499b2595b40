"""A run log's recording sent through rerun's native bindings (``rerun_bindings``) instead of
rerun's Python package, whose import costs ~0.45 s of CPU (its blueprint and archetype modules:
as much as seven small designs' logs), while the bindings load in ~15 ms. What the package adds on
top of them (descriptors, arrow types, constant batches, blueprints) comes from :mod:`.catalog`.

:class:`Recording` makes the calls rerun 0.41's ``RecordingStream`` makes of the bindings for
``log``, ``send_columns``, ``send_blueprint``, ``send_property`` and ``send_recording_name``;
``tests/integration/test_runlog_same_content.py`` checks that the files hold what rerun's own
writer wrote. A component is a :data:`Batch`: its descriptor as a plain tuple (which pickles,
unlike the bindings' descriptor) and its arrow array.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Sequence

import numpy as np
import pyarrow as pa
import rerun_bindings as rb

Descriptor = tuple[str, str | None, str | None]  # component, archetype, component type
Batch = tuple[Descriptor, pa.Array]
Call = tuple[str, list[Batch], bool]  # a log call: entity path, components, static


@functools.cache
def rerun_version() -> str:
    """The installed rerun's version (``rerun.__version__``), from the bindings' version line."""
    return str(rb.version()).split()[1]


@functools.cache
def _native(descriptor: Descriptor) -> rb.ComponentDescriptor:
    component, archetype, component_type = descriptor
    return rb.ComponentDescriptor(component, archetype=archetype, component_type=component_type)


def _components(batches: Iterable[Batch]) -> dict:
    """The components of a call, as the bindings take them; a component given twice: the first (as rerun)."""
    out: dict = {}
    for descriptor, array in batches:
        out.setdefault(_native(descriptor), array)
    return out


def column(descriptor: Descriptor, array: pa.Array, lengths: Sequence[int] | np.ndarray | None = None) -> Batch:
    """One component of :meth:`Recording.send_columns`: ``array`` cut into rows of ``lengths``
    (default 1 each), as rerun's ``ComponentColumn`` cuts it."""
    if lengths is None:
        offsets = np.arange(len(array) + 1, dtype=np.int32)
    else:
        offsets = np.concatenate((np.zeros(1, dtype=np.int32), np.cumsum(np.asarray(lengths), dtype=np.int32)))
    return descriptor, pa.ListArray.from_arrays(offsets, array)


def fixed_size_lists(values: np.ndarray, kind: pa.DataType) -> pa.Array:
    """Rows of ``values`` (points, normals, triangles) as the fixed-size list array ``kind``, the
    values converted to its item type (float32, uint32) as rerun's component batches convert them."""
    dtype = np.dtype(kind.value_type.to_pandas_dtype())
    flat = np.ascontiguousarray(values, dtype=dtype).ravel()
    return pa.FixedSizeListArray.from_arrays(pa.array(flat), type=kind)


def rgba(color: Sequence[int]) -> int:
    """An (r, g, b[, a]) colour as rerun's packed 0xRRGGBBAA integer."""
    r, g, b, *a = (int(c) for c in color)
    return (r << 24) | (g << 16) | (b << 8) | (a[0] if a else 255)


class Recording:
    """One recording stream encoded in memory (rerun's binary stream): :meth:`read` gives the
    file's bytes once :meth:`disconnect` has ended the stream (written its footer). Use it as a
    context manager: leaving it frees the recording (:meth:`close`)."""

    def __init__(self, application_id: str, recording_id: str) -> None:
        self.application_id = application_id
        self.native = rb.new_recording(
            application_id=application_id,
            recording_id=recording_id,
            make_default=False,
            make_thread_default=False,
            default_enabled=True,
            send_properties=True,
        )
        storage = rb.binary_stream(recording=self.native)
        assert storage is not None  # None only without a recording, and one is given
        self.storage = storage

    def log(self, path: str, batches: Iterable[Batch], static: bool = False) -> None:
        rb.log_arrow_msg(path, components=_components(batches), static_=static, recording=self.native)

    def send_columns(self, path: str, indexes: dict[str, pa.Array], columns: Iterable[Batch]) -> None:
        """Columns of rows (:func:`column`) at the time points ``indexes`` (timeline -> int64 array)."""
        rb.send_arrow_chunk(path, timelines=indexes, components=_components(columns), recording=self.native)

    def set_time(self, timeline: str, sequence: int) -> None:
        rb.set_time_sequence(timeline, sequence, recording=self.native)

    def send_property(self, name: str, batches: Iterable[Batch]) -> None:
        self.log(rb.new_property_entity_path([name]), batches, static=True)

    def send_recording_name(self, name: str) -> None:
        rb.send_recording_name(name, recording=self.native)

    def send_blueprint(self, calls: Iterable[Call], make_active: bool, make_default: bool) -> None:
        """A blueprint given as the log calls rerun makes of it, on its own stream (at blueprint
        time 0, as rerun's ``create_in_memory_blueprint``), sent to this recording."""
        stream = rb.new_blueprint(
            application_id=self.application_id, make_default=False, make_thread_default=False, default_enabled=True
        )
        rb.set_time_sequence("blueprint", 0, recording=stream)
        for path, batches, static in calls:
            rb.log_arrow_msg(path, components=_components(batches), static_=static, recording=stream)
        storage = rb.memory_recording(recording=stream)
        assert storage is not None  # as for the binary stream
        rb.send_blueprint(storage, make_active, make_default, recording=self.native)
        rb.disconnect(recording=stream)  # its threads end (see close)

    def disconnect(self) -> None:
        rb.disconnect(recording=self.native)

    def read(self) -> bytes | None:
        return self.storage.read(flush=True, flush_timeout_sec=math.inf)

    def close(self) -> None:
        """Free the recording: rerun keeps a dropped one (its batcher and sender threads, ~2 MiB)
        until orphaned recordings are cleaned up, which its Python package does when its
        ``RecordingStream`` is collected; without this a batch's client kept four threads and
        ~2 MiB for every run log it had written."""
        del self.storage, self.native
        rb.flush_and_cleanup_orphaned_recordings()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
