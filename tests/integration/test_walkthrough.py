"""The README's walk-through ("Walk-through: routing a cable across a bracket", issue 17) runs as written.

The walk-through sits between the markers ``<!-- walkthrough -->`` and ``<!-- /walkthrough -->``. Every
fenced ``sh`` block there is run as it stands (``bash -e -o pipefail``, from the repository's root; its
outputs go to ``out/walkthrough/``, which ``.gitignore`` keeps out of the repository); a fenced ``text``
block that follows it is what the block printed, stdout and stderr together. So that the README cannot
silently rot, each printed line the README shows must be in the real output:

- verbatim, for everything that does not depend on the anneal's last digits: ``inspect``'s report, the
  summary's first line (curve, obstacles, pieces), ``why``, the warnings, ``wrote ...`` and ``exit status``;
- ``clearance``: from ``tolerance`` on (the tolerance as resolved, and feasible / INFEASIBLE);
- a line starting with ``route`` (the summary's, and the one the walk-through's Python one-liner prints):
  with every decimal number masked (the chosen class, the classes listed and which were infeasible);
- ``length``, ``cost``, ``curvature``, ``search``, ``load`` / ``compile``: only that the line is there
  (their values move with the search's last digits and the machine).

Each file a ``wrote`` line names must have been written by this run. A second test checks that
``data/walkthrough/make_bracket.py`` still writes the drawing byte for byte.
"""

from __future__ import annotations

import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
OPEN, CLOSE = "<!-- walkthrough -->", "<!-- /walkthrough -->"
CLI = ROOT / ".venv" / "bin" / "splinesynth"
PRESENT_ONLY = {"length", "cost", "curvature", "search", "load", "compile"}  # values vary; the line must be there
FLOAT = re.compile(r"-?\d+\.\d+(?:e[-+]?\d+)?")

pytestmark = [
    pytest.mark.subprocess,
    pytest.mark.slow,
    pytest.mark.skipif(not CLI.exists(), reason="the walk-through runs .venv/bin/splinesynth: run `make setup`"),
]


@dataclass
class Step:
    """One ``sh`` block of the walk-through and the output the README shows for it (may be empty)."""

    script: str
    shown: list[str]


def walkthrough_text(readme: str) -> str:
    """The README's text between the walk-through markers (exactly one pair)."""
    assert readme.count(OPEN) == 1 and readme.count(CLOSE) == 1, f"README.md needs one {OPEN} ... {CLOSE}"
    start, end = readme.index(OPEN), readme.index(CLOSE)
    assert start < end
    return readme[start + len(OPEN) : end]


def steps(section: str) -> list[Step]:
    """The ``sh`` blocks in order, each with the ``text`` block after it (before the next ``sh`` block)."""
    found: list[Step] = []
    for info, body in re.findall(r"^```(\w*)\n(.*?)^```\s*$", section, flags=re.M | re.S):
        if info == "sh":
            found.append(Step(body, []))
        elif info == "text" and found and not found[-1].shown:
            found[-1].shown = body.rstrip("\n").splitlines()
    return found


def matches(shown: str, printed: list[str]) -> bool:
    """Whether the README's line ``shown`` is in the real output ``printed`` by the rules above."""
    words = shown.split()
    if not words:
        return True
    first = words[0]
    if first in PRESENT_ONLY:
        heads = {"load", "compile"} if first in {"load", "compile"} else {first}
        return any(line.split()[:1] and line.split()[0] in heads for line in printed)
    if first == "clearance" and " tolerance " in shown:
        tail = shown[shown.index(" tolerance ") :]
        return any(line.startswith("clearance ") and line.endswith(tail) for line in printed)
    if first == "route":
        return FLOAT.sub("#", shown) in {FLOAT.sub("#", line) for line in printed}
    return shown.rstrip() in printed


def test_the_walkthrough_section_is_there_and_complete():
    """The section has the commands the issue asks for, and the picture it embeds is in the repository
    (small enough to commit)."""
    section = walkthrough_text(README.read_text())
    scripts = "\n".join(step.script for step in steps(section))
    for needed in ("splinesynth inspect", "splinesynth synth", "--keep-in-layer", "cost.tolerance=", "--routes 3"):
        assert needed in scripts, needed
    assert "--start" in scripts and "--end" in scripts and "--json" in scripts and "| .venv/bin/python" in scripts
    assert all(step.shown for step in steps(section)), "every command's output is shown"
    pictures = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", section)
    assert pictures, "the preview picture is embedded"
    for picture in pictures:
        file = ROOT / picture
        assert file.is_file() and file.stat().st_size < 200_000, picture


def test_the_line_rules_tell_a_changed_summary_from_new_digits():
    """The comparison accepts other last digits but not another tolerance, route or verdict (so the
    walk-through test can fail)."""
    printed = [
        "clearance 2.50238 mm (certified, continuous curve; tolerance 2.5 mm = 2.5mm: feasible)",
        "route     route class 1 of 6; best of each class: route class 1 of 6: 0.124173, drawn path: 0.39 (infeasible)",
        "search    100 evaluations, 6 outer loops (unchanged), 1.3 ms, seed 12345678",
        "compile   30 s (numba, once in this environment; not in the search time)",
    ]
    assert matches("clearance 2.5001 mm (certified, continuous curve; tolerance 2.5 mm = 2.5mm: feasible)", printed)
    assert not matches("clearance 2.5 mm (certified, continuous curve; tolerance 3 mm = 3mm: feasible)", printed)
    assert not matches("clearance 2.5 mm (certified, continuous curve; tolerance 2.5 mm = 2.5mm: INFEASIBLE)", printed)
    assert matches(
        "route     route class 1 of 6; best of each class: route class 1 of 6: 0.12, drawn path: 0.4 (infeasible)",
        printed,
    )
    assert not matches("route     route class 2 of 6; best of each class: route class 2 of 6: 0.12", printed)
    assert matches("search    5 evaluations, 1 outer loops (unchanged), 9 ms, seed 1", printed)
    assert matches("load      0.5 s (the kernels, from numba's cache; not in the search time)", printed)
    assert not matches("why       infeasible: no route keeps 12 from the obstacles", printed)


def test_the_walkthrough_runs_as_written():
    """Run every command of the walk-through; each must exit 0 (the infeasible case says its exit
    status itself) and print what the README shows, by the rules in the module docstring."""
    section = walkthrough_text(README.read_text())
    started = time.time() - 1.0  # file times may be coarser than the clock
    for step in steps(section):
        done = subprocess.run(
            ["bash", "-e", "-o", "pipefail", "-c", step.script],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=600,
        )
        printed = [line.rstrip() for line in (done.stdout + done.stderr).splitlines()]
        context = f"\n$ {step.script}\n--- printed:\n{done.stdout}{done.stderr}"
        assert done.returncode == 0, f"exit status {done.returncode}{context}"
        missing = [line for line in step.shown if not matches(line, printed)]
        assert not missing, f"the README shows lines the command no longer prints: {missing}{context}"
        for line in printed:
            if line.startswith("wrote "):
                written = ROOT / line.split()[1].rstrip(":")
                assert written.is_file() and written.stat().st_mtime >= started, f"{line}{context}"


def test_make_bracket_writes_the_drawing_byte_for_byte(tmp_path):
    """data/walkthrough/bracket.dxf is what its script writes (the drawing is reproducible)."""
    target = tmp_path / "bracket.dxf"
    done = subprocess.run(
        [sys.executable, str(ROOT / "data" / "walkthrough" / "make_bracket.py"), str(target)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert target.read_bytes() == (ROOT / "data" / "walkthrough" / "bracket.dxf").read_bytes()
