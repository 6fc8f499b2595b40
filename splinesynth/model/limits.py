"""Resource limits of one run (``[limits]`` in the settings, ``--max-*`` / ``--time-limit`` on the
command line): a drawing beyond them is refused with an InputError that names the limit and how to
raise it, before the work that would take unbounded time or memory. The time limit is different:
a run that reaches it stops cleanly with the best curve found so far (see ``pipeline.synth``)."""

from __future__ import annotations

from dataclasses import dataclass

from splinesynth.errors import InputError


@dataclass(frozen=True)
class LimitsSettings:
    """``[limits]``: file_size (bytes of a drawing), entities (DXF entities read, block references
    expanded), vertices (of all flattened obstacle contours), pieces (convex pieces of all
    obstacles), time (seconds per run; checked between restarts and guard rounds)."""

    file_size: int = 64 * 2**20
    entities: int = 100_000
    vertices: int = 20_000
    pieces: int = 10_000
    time: float = 600.0


OPTIONS = {"file_size": "--max-file-size", "entities": "--max-entities", "vertices": "--max-vertices",
           "pieces": "--max-pieces", "time": "--time-limit"}
KINDS = {"file_size": (int, "BYTES"), "entities": (int, "N"), "vertices": (int, "N"), "pieces": (int, "N"),
         "time": (float, "S")}


def add_limit_options(parser, what: str) -> None:
    """The --max-* / --time-limit options of a command (``what``: what happens beyond a limit)."""
    group = parser.add_argument_group(f"limits (also [limits] in the settings): {what}")
    for key, option in OPTIONS.items():
        kind, metavar = KINDS[key]
        group.add_argument(option, dest=f"limit_{key}", type=kind, metavar=metavar,
                           help=f"[limits] {key} (default {getattr(LimitsSettings, key)})")


def limit_assignments(args) -> list[str]:
    """The --max-* / --time-limit options given, as ``limits.KEY=VALUE`` settings, each checked
    first under its option's name (so an error says --max-pieces, not --set)."""
    from splinesynth.model.settings import validate_settings
    given = {key: getattr(args, f"limit_{key}") for key in OPTIONS if getattr(args, f"limit_{key}", None) is not None}
    for key, value in given.items():
        validate_settings({"limits": {key: value}}, OPTIONS[key])
    return [f"limits.{key}={value!r}" for key, value in given.items()]


def limits_from(args) -> LimitsSettings:
    """The limits a command's options ask for (the defaults for the others), validated."""
    from splinesynth.model.settings import parse_assignments
    return LimitsSettings(**parse_assignments(limit_assignments(args)).get("limits", {}))


def check(limits: LimitsSettings, name: str, count: float, where: str, what: str) -> None:
    """InputError when ``count`` exceeds the limit ``name``; the message says how to raise it."""
    limit = getattr(limits, name)
    if count > limit:
        raise InputError(f"{where}: {what} ({count:g}) exceed the limit [limits] {name} = {limit:g}; "
                         f"raise it with {OPTIONS[name]} N or --set limits.{name}=N")
