"""Find the designs of a batch: every ``*.dxf`` / ``*.stl`` (any case) under a folder, each with
the settings file that applies to it, and the hashes that decide whether ``--resume`` may skip it.

Settings per design: its sidecar (same stem, ``.toml``), else the nearest ``splinesynth.toml`` in
its folder or a folder above it up to the batch folder, else none (the built-in defaults). Hidden
files and folders, the output folder and symlinks that lead out of the batch folder are skipped,
so nothing outside OUTDIR is ever written for a design.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections import Counter
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from splinesynth.errors import InputError
from splinesynth.io.readers import READERS

DESIGN_SUFFIXES = tuple(READERS)  # every format a reader is registered for
FOLDER_DEFAULT = "splinesynth.toml"


@dataclass(frozen=True)
class Design:
    """One design file found under the batch folder.

    path : relative POSIX path under the batch folder (the row's key, e.g. ``ducts/duct_1.dxf``).
    source : the file as the user named it (batch folder + path).
    config : the settings file that applies (sidecar or folder default), or None.
    output_base : relative POSIX path of the outputs without extension (``ducts/duct_1``).
    """

    path: str
    source: Path
    config: Path | None
    output_base: str


def _inside(path: Path, root: Path) -> bool:
    try:
        path.resolve().relative_to(root)
    except ValueError:
        return False
    return True


def settings_file(design: Path, root: Path) -> Path | None:
    """The sidecar of ``design``, else the nearest folder default up to ``root``, else None."""
    sidecar = design.with_suffix(".toml")
    if sidecar.is_file():
        return sidecar
    folder = design.parent
    while True:
        candidate = folder / FOLDER_DEFAULT
        if candidate.is_file():
            return candidate
        if folder == root or folder.parent == folder:
            return None
        folder = folder.parent


def discover(root: str | Path, exclude: str | Path | None = None) -> list[Design]:
    """The designs under ``root``, sorted by relative path; ``exclude`` (the output folder) and
    anything hidden are not searched. InputError when ``root`` is not a folder."""
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{root}: not a folder")
    real_root = root.resolve()
    skip = Path(exclude).resolve() if exclude is not None else None
    found: list[Path] = []
    for folder, dirs, files in os.walk(root):
        here = Path(folder)
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and (here / d).resolve() != skip)
        for name in files:
            path = here / name
            if not name.startswith(".") and path.suffix.lower() in DESIGN_SUFFIXES and _inside(path, real_root):
                found.append(path)
    rel = {p: PurePosixPath(p.relative_to(root).as_posix()) for p in found}
    stems = Counter(str(r.with_suffix("")).lower() for r in rel.values())
    designs = []
    for path in sorted(found, key=lambda p: str(rel[p])):
        r = rel[path]
        base = r.with_suffix("")
        if stems[str(base).lower()] > 1:  # part.dxf beside part.stl: keep their outputs apart
            base = base.with_name(f"{base.name}_{r.suffix[1:].lower()}")
        designs.append(Design(str(r), path, settings_file(path, root), str(base)))
    return designs


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def settings_hash(config: Path | None, config_data: bytes | None, root: Path, options: dict) -> str:
    """Digest of everything but the input drawing that shapes a design's outputs: which settings
    file applies and its bytes, and the batch options (formats, version)."""
    name = Path(os.path.relpath(config, root)).as_posix() if config is not None else None
    digest = {
        "config": name,
        "config_hash": sha256(config_data) if config_data is not None else None,
        "options": options,
    }
    return sha256(json.dumps(digest, sort_keys=True).encode())
