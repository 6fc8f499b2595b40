"""Command line: ``splinesynth synth | inspect | view | batch``. Heavy modules are imported inside
the command that needs them. Exit status: 0 done, 2 bad input (one line, no traceback unless
--debug; every output path is checked before the run), 3 infeasible (the best curve found is
still written, marked infeasible), 4 ``synth --view`` could not start the viewer (the outputs are
written), 130 interrupted (SIGINT), 143 terminated (SIGTERM).

``synth --json`` prints one JSON object on stdout (the summary's record, see
``model/summary.py``, plus the input, the outputs and the exit status; ``{"error": ...}`` when
the run fails) and sends every line for people to stderr."""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import logging
import os
import signal
import sys
import threading
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, TextIO

from splinesynth.cli.options import (
    add_import_options,
    add_limit_options,
    add_route_options,
    import_options,
    limit_assignments,
    route_assignments,
)
from splinesynth.cli.view import add_view_parser
from splinesynth.errors import InputError, SynthError
from splinesynth.model.units import unit_suffix

EXIT_OK, EXIT_INPUT, EXIT_INFEASIBLE, EXIT_NO_VIEWER, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 2, 3, 4, 130, 143
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE: the reader of stdout went away

SYNTH_EPILOG = """\
routes:
  the curve's ends come from the PATH layer of a drawing, from the settings ([curve] start, end
  or path in the sidecar TOML), or from --start / --end, in that order of precedence (last wins):
    splinesynth synth part.dxf -o curve.dxf --start 0,5 --end 120,40
    splinesynth synth part.stl -o route.step --start=-26,9.5,8 --end=4.5,9.5,8
    splinesynth synth part.dxf -o curve.dxf --set 'curve.start=[0, 5]' --set 'curve.end=[120, 40]'

settings (--set SECTION.KEY=VALUE, values in TOML syntax, or a bare word):
    --set cost.tolerance=0.5        a clearance band in drawing units
    --set cost.tolerance=2.5mm      a length with a unit (also 0.1in, '3 cm'), converted to the
                                    drawing's units; a unitless drawing refuses it (name its units
                                    with --units)
    --set cost.tolerance=3%         a share of the chord (the default is 2.5%: it moves with the
                                    ends; the summary says what it resolved to)
    --set curve.control_points=8 --set anneal.restarts=8 --set 'curve.path=[[0, 0], [5, 9], [10, 0]]'

--json prints one JSON object on stdout (everything the summary says, plus the outputs and the
exit status) and sends the lines for people to stderr.
"""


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
        epilog=SYNTH_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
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
        "--routes",
        type=int,
        metavar="K",
        help="route classes searched and written: the best curve of each of the top K classes goes to "
        "layers SYNTH_ROUTE_2... in a DXF and to 'alternatives' in the JSON ([anneal] routes, default 3; "
        "0: anneal from the drawn path only)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override one setting, e.g. --set cost.K1=100 or --set cost.tolerance=2.5mm (repeatable; see below)",
    )
    rrd = p.add_mutually_exclusive_group()
    rrd.add_argument("--rrd", metavar="PATH", help="run log for the rerun viewer (default: first OUT with .rrd)")
    rrd.add_argument("--no-rrd", action="store_true", help="do not write a run log")
    p.add_argument(
        "--view",
        action="store_true",
        help=f"open the run log in the rerun viewer afterwards (exit status {EXIT_NO_VIEWER} if it cannot start)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object with everything the summary says on stdout; the summary goes to stderr",
    )
    add_route_options(p)
    add_import_options(p)
    add_limit_options(
        p, "a drawing beyond one is refused (exit status 2); at the time limit the run stops with the best curve so far"
    )
    p.set_defaults(func=_run_synth)


def _run_synth(args: argparse.Namespace) -> int:
    from splinesynth.cli.outputs import check_outputs

    outputs = [Path(o) for o in args.output]
    rrd = None if args.no_rrd else (Path(args.rrd) if args.rrd else outputs[0].with_suffix(".rrd"))
    # before any work: a refusal must not cost a run (--tube-diameter counts as its --set)
    check_outputs(args.input, args.config, outputs, rrd, [*args.set, *route_assignments(args)])
    stdout = sys.stdout
    with contextlib.ExitStack() as stack:
        if args.json:
            stdout = stack.enter_context(_stdout_to_stderr())
        previews = [out for out in outputs if out.suffix.lower() == ".png"]
        writer = None
        if rrd is not None or previews:  # the writer process starts now: its imports (run log, preview) while we work
            from splinesynth.io.runlog.process import RunLogWriter

            writer = stack.enter_context(RunLogWriter(*([rrd] if rrd is not None else []), *previews))
        status = _synth(args, outputs, writer)
        if writer is not None:
            writer.write()
            for out in previews:
                print(f"wrote {out}")
        if rrd is not None:
            print(f"wrote {rrd}  (open with: splinesynth view {rrd})")
            if args.view:
                from splinesynth.cli.view import view

                status.viewer = view(rrd)
    code = status.finish()
    if args.json:
        record = status.record | {"run_log": str(rrd) if rrd is not None else None, "exit_status": code}
        print_json(record, stdout)
    return code


@contextlib.contextmanager
def _stdout_to_stderr() -> Iterator[TextIO]:
    """While the run works, whatever is printed on stdout (by Python, by a library's C code, by
    a child process) goes to stderr; yields the real stdout, for the one JSON object at the end."""
    real = sys.stdout
    try:
        real.flush()
        fd, saved = real.fileno(), os.dup(real.fileno())
        os.dup2(sys.stderr.fileno(), fd)
    except (AttributeError, OSError, ValueError):  # not a file descriptor (a test's capture): Python only
        fd = saved = -1
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield real
    finally:
        if saved >= 0:
            sys.stderr.flush()
            os.dup2(saved, fd)
            os.close(saved)


def print_json(record: dict[str, Any], stream: TextIO) -> None:
    """One JSON object on one line (strict JSON: non-finite numbers as null)."""
    from splinesynth.model.summary import finite_or_none

    print(json.dumps(finite_or_none(record), allow_nan=False), file=stream, flush=True)


class _SynthStatus:
    """The result of `synth`, its JSON record, and the exit status it calls for, once every file
    is written (and the viewer, with --view, has run: ``viewer`` is its exit status)."""

    def __init__(self, args: argparse.Namespace, result, record: dict[str, Any]) -> None:
        self.args, self.result, self.record = args, result, record
        self.viewer = 0

    def finish(self) -> int:
        result = self.result
        if not result.feasible:
            what = "surface" if hasattr(result, "surface") else "curve"
            reason = getattr(result, "infeasibility", "")
            unit = unit_suffix(result.problem.units)
            print(
                f"splinesynth: {self.args.input}: {reason or 'infeasible'}; the best {what} found keeps "
                f"{result.clearance:.6g}{unit} of the tolerance {float(result.problem.cost.tolerance):.6g}{unit}; "
                "written anyway",
                file=sys.stderr,
            )
            return EXIT_INFEASIBLE
        if self.viewer != 0:
            print(f"splinesynth: the viewer did not start (status {self.viewer})", file=sys.stderr)
            return EXIT_NO_VIEWER
        return EXIT_OK


def _synth(args: argparse.Namespace, outputs: list[Path], writer=None) -> _SynthStatus:
    """Load, synthesize, print the summary and write the outputs; ``writer`` (a RunLogWriter) is
    handed the problem at once and the result at the end, and writes its own paths (.rrd, .png)."""
    from splinesynth import load_problem, synthesize, write
    from splinesynth.cli.progress import problem_kind, synthesis_progress, warm_up

    problem = load_problem(
        args.input,
        config=args.config,
        assignments=[
            *args.set,
            *limit_assignments(args),
            *route_assignments(args),
            *([f"anneal.routes={args.routes}"] if args.routes is not None else []),
        ],
        import_options=import_options(args),
    )
    if writer is not None:  # the preview's static layer is drawn while the kernels load and the search runs
        writer.prepare(problem)
    kernels = warm_up(problem_kind(problem))  # timed apart: compiling (or loading) them is not searching
    with synthesis_progress():
        result = synthesize(problem, seed=args.seed)
    if writer is not None:  # the run log and the previews are written while the other outputs are
        writer.send(result)
    pieces = sum(len(o.pieces) for o in problem.obstacles)
    print(f"{args.input}: {_describe(problem)}, {len(problem.obstacles)} obstacles ({pieces} convex pieces)")
    from splinesynth.cli.outputs import with_tube_check
    from splinesynth.model.summary import render

    record = with_tube_check(result.summary_record(), result, outputs)  # the tube mesh's writers reuse its check
    print(render(record))
    if kernels.compiled:
        print(f"compile   {kernels.seconds:.1f} s (numba, once in this environment; not in the search time)")
    else:
        print(f"load      {kernels.seconds:.2f} s (the kernels, from numba's cache; not in the search time)")
    if result.stopped:
        print(
            f"splinesynth: warning: {args.input}: {result.stopped}; the best result so far is written", file=sys.stderr
        )
    for out in outputs:
        if writer is None or out not in writer.paths:
            write(result, out)
            print(f"wrote {out}")
    record = {
        "input": str(args.input),
        "problem": _describe(problem),
        "obstacles": len(problem.obstacles),
        "convex_pieces": pieces,
        **record,
        "compile_seconds": kernels.seconds if kernels.compiled else None,
        "load_seconds": None if kernels.compiled else kernels.seconds,
        "outputs": [str(out) for out in outputs],
    }
    return _SynthStatus(args, result, record)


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
    """Run one command and return its exit status; without ``argv`` the command is the process's own
    (``sys.argv``: the console script, ``python -m splinesynth``), which exits right after."""
    parser = build_parser()
    args = parser.parse_args(argv)
    warnings.simplefilter("default")
    warnings.simplefilter("ignore", ResourceWarning)  # Python's default; e.g. the run-log writer left to exit
    warnings.showwarning = _show_warning
    previous = signal.getsignal(signal.SIGTERM)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
    notices, own = _NoticeHandler(), logging.getLogger("splinesynth")
    level = own.level
    own.addHandler(notices)  # one-line notices, e.g. before a CoACD decomposition
    own.setLevel(logging.INFO)
    try:
        return args.func(args)
    except KeyboardInterrupt as exc:
        terminated = isinstance(exc, Terminated)
        print(f"splinesynth: {'terminated' if terminated else 'interrupted'}; no partial output left", file=sys.stderr)
        return _failed(
            args, "terminated" if terminated else "interrupted", EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
        )
    except BrokenPipeError:  # stdout closed by its reader (`| head`): quiet, as a Unix tool dies of SIGPIPE
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except (SynthError, OSError) as exc:
        if args.debug:
            raise
        message = str(exc) if isinstance(exc, SynthError) else f"{exc.filename or ''}: {exc.strerror or exc}"
        print(f"splinesynth: error: {message}", file=sys.stderr)
        return _failed(args, message, EXIT_INPUT if isinstance(exc, (InputError, OSError)) else 1)
    finally:
        own.removeHandler(notices)
        own.setLevel(level)
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, previous)
        if argv is None:  # the process's own command line: the process ends with this command
            gc.freeze()  # so its objects die with it; the interpreter's last collections skip them (0.25 s)


def _failed(args: argparse.Namespace, message: str, code: int) -> int:
    """The exit status of a failed command; with --json also its one JSON object on stdout."""
    if getattr(args, "json", False):
        print_json({"input": getattr(args, "input", None), "error": message, "exit_status": code}, sys.stdout)
    return code


class _NoticeHandler(logging.Handler):
    """Log records of splinesynth's own modules (INFO and up) as plain lines on the stderr of the moment."""

    def emit(self, record: logging.LogRecord) -> None:
        print(self.format(record), file=sys.stderr, flush=True)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"splinesynth: warning: {message}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
