"""What became of each entity of one read: its outcomes (outline, hole, fill, path, skipped, ...)
for the inspect report, the skipped ones with their reasons, and the warnings that sum them up,
one line per layer, entity type and reason (with one example where the reason has details)."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from splinesynth.io.dxf.entities import Found, Skip


class Tally:
    """State of one read: what was found, skipped and said."""

    def __init__(self, path: Path):
        self.path = path
        self.state: dict[int, tuple[Found, set[str]]] = {}
        self.skipped: list[str] = []
        self.skips: list[tuple[str, str, str, str, str]] = []  # (label, layer, type, reason, detail)
        self.notes: Counter = Counter()
        self.examples: dict[tuple[str, str, str], str] = {}
        self.said: list[str] = []  # free-form warnings, in order
        self.headline: list[str] = []  # said before every other warning of the read

    def outcome(self, found: Found, what: str) -> None:
        """Record what became of an entity; later stages refine "shape" into roles or reasons."""
        entry = self.state.setdefault(id(found), (found, set()))
        entry[1].discard("shape")
        entry[1].add(what)

    def counts(self) -> tuple[tuple[str, str, str, int], ...]:
        tally = Counter((f.layer, f.dxftype, "+".join(sorted(what))) for f, what in self.state.values())
        return tuple(sorted((layer, kind, what, n) for (layer, kind, what), n in tally.items()))

    def skip(self, found: Found, reason: Skip, detail: str = "") -> None:
        """An entity left out: listed with its reason (and ``detail``, e.g. where it is) and summed
        up in one warning per layer, type and reason, which shows the first detail as an example."""
        self.outcome(found, "annotation" if not reason.warn else "skipped")
        if reason.warn:
            self.skipped.append(f"{found.label} on layer {found.layer}: {reason.reason}{detail}")
            self.skips.append((found.label, found.layer, found.dxftype, reason.reason, detail))
            key = (found.layer, found.dxftype, reason.reason)
            self.notes[key] += 1
            if detail:
                self.examples.setdefault(key, f"{found.label}{detail}")

    def expanded(self, found: Found, note: str | None) -> None:
        self.outcome(found, "expanded")
        if note:
            self.notes[(found.layer, found.dxftype, note)] += 1

    def say(self, message: str) -> None:
        """A warning of its own line (the path is prepended)."""
        self.said.append(f"{self.path}: {message}")

    def warnings(self) -> list[str]:
        out = []
        for key, count in sorted(self.notes.items()):
            layer, kind, reason = key
            what = f"{count} {kind}" if count > 1 else kind
            verb = "" if kind == "INSERT" and reason.startswith("XCLIP") else " skipped"
            example = self.examples.get(key)
            tail = f" (e.g. {example})" if example and count > 1 else (f" ({example})" if example else "")
            out.append(f"{self.path}: layer {layer}: {what}{verb}: {reason}{tail}")
        return out + self.said
