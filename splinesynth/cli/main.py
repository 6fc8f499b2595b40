"""Command line: ``splinesynth synth | inspect | view | batch``. Heavy modules are imported inside
the command that needs them. Exit status: 0 done, 2 bad input (one line, no traceback unless
--debug), 3 infeasible (the best curve found is still written, marked infeasible), 130
interrupted (SIGINT), 143 terminated (SIGTERM)."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import warnings
from collections.abc import Sequence
from pathlib import Path

from splinesynth.cli.options import add_import_options, add_limit_options, import_options, limit_assignments
from splinesynth.cli.view import add_view_parser
from splinesynth.errors import InputError, SynthError

EXIT_OK, EXIT_INPUT, EXIT_INFEASIBLE, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 2, 3, 130, 143


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C, so every cleanup path runs."""


def _terminate(signum, frame) -> None:
    raise Terminated()


def _add_synth_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "synth",
        help="synthesize a curve (or a surface patch) around the obstacles of a drawing",
        description="Synthesize a B-spline curve, or with a [surface] section a B-spline "
        "patch, around the obstacles of IN and write it.",
    )
    p.add_argument(
        "input",
        metavar="IN",
        help="drawing (.dxf) with obstacles and a PATH polyline, or a mesh "
        "(.stl, .obj, .ply, .off) of solid obstacles with the path or "
        "patch in the settings",
    )
    p.add_argument(
        "-o",
        "--output",
        action="append",
        metavar="OUT",
        required=True,
        help="output file; the extension picks the format; may be given several times",
    )
    p.add_argument("--config", metavar="F", help="settings TOML (default: IN's .toml sidecar if present)")
    p.add_argument("--seed", type=int, help="random seed (default: [anneal] seed)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override one setting, e.g. --set cost.K1=100 (repeatable)",
    )
    rrd = p.add_mutually_exclusive_group()
    rrd.add_argument("--rrd", metavar="PATH", help="run log for the rerun viewer (default: first OUT with .rrd)")
    rrd.add_argument("--no-rrd", action="store_true", help="do not write a run log")
    p.add_argument("--view", action="store_true", help="open the run log in the rerun viewer afterwards")
    add_import_options(p)
    add_limit_options(
        p, "a drawing beyond one is refused (exit status 2); at the time limit the run stops with the best curve so far"
    )
    p.set_defaults(func=_run_synth)


def _run_synth(args: argparse.Namespace) -> int:
    import contextlib

    outputs = [Path(o) for o in args.output]
    rrd = None if args.no_rrd else (Path(args.rrd) if args.rrd else outputs[0].with_suffix(".rrd"))
    with contextlib.ExitStack() as stack:
        if rrd is not None:  # start the run-log writer now: it imports rerun while we work
            from splinesynth.io.runlog.process import RunLogWriter

            logger = stack.enter_context(RunLogWriter(rrd))
        status = _synth(args, outputs, logger.send if rrd is not None else None)
        if rrd is not None:
            logger.write()
            print(f"wrote {rrd}  (open with: splinesynth view {rrd})")
            if args.view:
                from splinesynth.cli.view import view

                view(rrd)
    return status.finish()


class _SynthStatus:
    """The result of `synth` and the exit status it calls for, once every file is written."""

    def __init__(self, args: argparse.Namespace, result) -> None:
        self.args, self.result = args, result

    def finish(self) -> int:
        result = self.result
        if not result.feasible:
            what = "surface" if hasattr(result, "surface") else "curve"
            print(
                f"splinesynth: {self.args.input}: infeasible: the best {what} found keeps {result.clearance:.6g} "
                f"of the tolerance {result.problem.cost.tolerance:.6g}; written anyway",
                file=sys.stderr,
            )
            return EXIT_INFEASIBLE
        return EXIT_OK


def _synth(args: argparse.Namespace, outputs: list[Path], send_log=None) -> _SynthStatus:
    from splinesynth import load_problem, synthesize, write
    from splinesynth.io.writers import writer_for

    problem = load_problem(
        args.input,
        config=args.config,
        assignments=[*args.set, *limit_assignments(args)],
        import_options=import_options(args),
    )
    for out in outputs:  # fail on an unknown format before the run, not after it
        writer_for(out)
    result = synthesize(problem, seed=args.seed)
    if send_log is not None:  # the run log is written while the other outputs are
        send_log(result)
    print(
        f"{args.input}: {_describe(problem)}, {len(problem.obstacles)} obstacles "
        f"({sum(len(o.pieces) for o in problem.obstacles)} convex pieces)"
    )
    print(result.summary())
    if result.stopped:
        print(
            f"splinesynth: warning: {args.input}: {result.stopped}; the best result so far is written", file=sys.stderr
        )
    for out in outputs:
        write(result, out)
        print(f"wrote {out}")
    return _SynthStatus(args, result)


def _describe(problem) -> str:
    """What is synthesized, in a few words."""
    surface = getattr(problem, "initial_surface", None)
    if surface is not None:
        return (
            f"surface patch of {surface.n_control_u}x{surface.n_control_v} control points, order "
            f"{surface.order_u}x{surface.order_v}, edges {problem.edges}"
        )
    curve = problem.initial_curve
    return f"{curve.dim}D curve of {curve.n_control} control points, order {curve.order}"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="splinesynth", description="B-spline curves synthesized around obstacles by simulated annealing."
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_synth_parser(subparsers)
    from splinesynth.cli.batch import add_batch_parser

    add_batch_parser(subparsers)
    add_view_parser(subparsers)
    from splinesynth.cli.inspect import add_inspect_parser

    add_inspect_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.simplefilter("default")
    warnings.simplefilter("ignore", ResourceWarning)  # Python's default; e.g. the run-log writer left to exit
    warnings.showwarning = _show_warning
    previous = signal.getsignal(signal.SIGTERM)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
    try:
        return args.func(args)
    except KeyboardInterrupt as exc:
        terminated = isinstance(exc, Terminated)
        print(f"splinesynth: {'terminated' if terminated else 'interrupted'}; no partial output left", file=sys.stderr)
        return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
    except (SynthError, OSError) as exc:
        if args.debug:
            raise
        message = str(exc) if isinstance(exc, SynthError) else f"{exc.filename or ''}: {exc.strerror or exc}"
        print(f"splinesynth: error: {message}", file=sys.stderr)
        return EXIT_INPUT if isinstance(exc, (InputError, OSError)) else 1
    finally:
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, previous)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"splinesynth: warning: {message}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
