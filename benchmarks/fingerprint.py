"""Fingerprints of synthesis results, to show that a refactoring changed no result bit.

    python benchmarks/fingerprint.py --save before.json     # on the old tree
    python benchmarks/fingerprint.py --check before.json    # on the new tree: exit 1 on any change

Each case is loaded and synthesized through the public API only (``load_problem``,
``synthesize``), so the script runs unchanged across a reorganisation of the package; a
fingerprint is the SHA-256 of the result's control points and knots (bytes) plus the repr of
its cost terms and certified clearance.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

import splinesynth as ss

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT.parent / "shared" / "corpus"
CASES = {
    **{f"fig{n}": (ROOT / "data" / "paper" / f"fig{n}.dxf", None) for n in ("05", "06", "08", "09", "11", "12", "14")},
    "fig15": (ROOT / "data" / "paper" / "fig15.stl", None),
    "example012": (CORPUS / "stl" / "openscad_example012_ascii.stl", ROOT / "data" / "routes" / "example012.toml"),
}


def fingerprint(path: Path, config: Path | None) -> dict:
    """The fingerprint of one synthesis with the problem's own seed."""
    problem = ss.load_problem(path, config=config) if config else ss.load_problem(path)
    result = ss.synthesize(problem)
    shape = getattr(result, "curve", None) or result.surface
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(shape.control_points).tobytes())
    for name in ("knots", "knots_u", "knots_v"):
        if hasattr(shape, name):
            digest.update(np.ascontiguousarray(getattr(shape, name)).tobytes())
    return {
        "control_points": digest.hexdigest(),
        "cost": repr(sorted(result.cost.items())),
        "clearance": repr(float(result.clearance)),
        "evaluations": int(result.evaluations),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--save", type=Path)
    group.add_argument("--check", type=Path)
    args = parser.parse_args()
    prints = {name: fingerprint(*case) for name, case in CASES.items() if case[0].exists()}
    if args.save:
        args.save.write_text(json.dumps(prints, indent=1) + "\n")
        print(f"{len(prints)} fingerprints saved to {args.save}")
        return 0
    old = json.loads(args.check.read_text())
    changed = [name for name in old if prints.get(name) != old[name]]
    for name in old:
        print(f"{name:12s} {'CHANGED' if name in changed else 'identical'}")
    return 1 if changed else 0


if __name__ == "__main__":
    sys.exit(main())
