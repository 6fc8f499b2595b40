"""Atomic file output: write to a temporary file beside the target, then rename, so a failure or
an interruption never leaves a half-written file."""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path

from splinesynth.errors import ExportError


def _new_temp_file(target: Path) -> Path:
    """A new empty file beside ``target`` with the mode a plain ``open`` gives (0o666 less the
    umask; ``tempfile.mkstemp`` would make every output private, 0o600)."""
    while True:
        tmp = target.parent / f".{target.name}.{secrets.token_hex(6)}.part"
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            return tmp
        except FileExistsError:
            continue


@contextlib.contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """Yield a temporary path in the target's folder (created if needed); on success it replaces
    ``target``, on any exception it is removed."""
    target = Path(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ExportError(f"{target}: cannot create the output folder ({exc.strerror})") from None
    tmp_path = _new_temp_file(target)
    try:
        yield tmp_path
        if target.exists():
            shutil.copymode(target, tmp_path)  # replacing a file keeps its permissions
        os.replace(tmp_path, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise
