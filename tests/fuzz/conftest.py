"""Fuzzing: ``FUZZ_EXAMPLES`` (default 500 per test, about 20 s in all) sets how many inputs each
hypothesis test tries; ``make fuzz`` raises it. The summary line counts the inputs tried and those
that escaped as anything but InputError (each such escape also fails its test)."""

from __future__ import annotations

import os

TALLY = {"tried": 0, "escaped": 0}
EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "500"))


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if TALLY["tried"]:
        terminalreporter.write_line(
            f"fuzz: {TALLY['tried']} inputs tried, {TALLY['escaped']} escaped as a non-InputError "
            f"(FUZZ_EXAMPLES={EXAMPLES} per test)"
        )
