"""Progress of a batch on stderr: a tqdm bar with ETA on a terminal, else one plain line per
finished design (for logs and CI), with the same counts and estimate."""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return (
        f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"
        if seconds >= 3600
        else f"{seconds // 60}:{seconds % 60:02d}"
    )


class Progress:
    """``update(row)`` after each design; ``close()`` at the end (also after an interrupt)."""

    def __init__(self, total: int, *, skipped: int = 0, stream: TextIO | None = None, bar: bool | None = None) -> None:
        self.stream = stream or sys.stderr
        self.total, self.done, self.failed = total, 0, 0
        self.start = time.monotonic()
        self.bar = None
        if bar if bar is not None else self.stream.isatty():
            from tqdm import tqdm

            self.bar = tqdm(
                total=total, unit="design", file=self.stream, dynamic_ncols=True, desc="batch", smoothing=0.1
            )
        if skipped:
            self._print(f"batch: {skipped} designs unchanged since the last run, skipped (--resume)")

    def _print(self, line: str) -> None:
        if self.bar is not None:
            self.bar.write(line, file=self.stream)
        else:
            print(line, file=self.stream, flush=True)

    def update(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.failed += row["status"] == "failed"
        if self.bar is not None:
            self.bar.set_postfix_str(f"{self.failed} failed", refresh=False)
            self.bar.update(1)
            if row["status"] == "failed":
                self._print(f"{row['path']}: failed: {row['error']}")
            return
        elapsed = time.monotonic() - self.start
        eta = elapsed / self.done * (self.total - self.done)
        detail = f": {row['error']}" if row["status"] == "failed" else ""
        self._print(
            f"batch [{self.done}/{self.total}] {row['path']} {row['status']}{detail} "
            f"(elapsed {_clock(elapsed)}, eta {_clock(eta)})"
        )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
