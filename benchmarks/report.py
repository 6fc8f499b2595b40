"""Shared by the benchmark scripts: the machine line, results.json merging, and replacing a marked
block of README.md with a script's markdown table."""

from __future__ import annotations

import json
import os
import platform
import re
import subprocess
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results.json"
README = ROOT / "README.md"


def machine() -> str:
    """CPU model, cores, Python, date and commit: the context every table needs."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    commit = (
        subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT).stdout.strip()
        or "unknown"
    )
    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"{time.strftime('%Y-%m-%d')}, commit {commit}"
    )


def save(section: str, data: dict) -> None:
    """Merge one script's results into benchmarks/results.json under ``section``."""
    results = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    results[section] = data
    RESULTS.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")


def update_readme(section: str, markdown: str) -> None:
    """Replace the text between <!-- bench:SECTION --> and <!-- /bench:SECTION --> in README.md."""
    text = README.read_text()
    begin, end = f"<!-- bench:{section} -->", f"<!-- /bench:{section} -->"
    if begin not in text:
        return
    pattern = re.compile(re.escape(begin) + ".*?" + re.escape(end), re.S)
    README.write_text(pattern.sub(lambda _: f"{begin}\n{markdown.strip()}\n{end}", text))


def publish(section: str, lines: list[str], data: dict) -> None:
    """Print a script's table (after the machine line), save its data, and put it in the README."""
    markdown = f"Machine: {machine()}\n\n" + "\n".join(lines)
    print(markdown)
    save(section, data)
    update_readme(section, markdown)
