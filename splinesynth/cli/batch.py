"""``splinesynth batch DIR -o OUTDIR``: every design under a folder, on local worker processes or
an existing Dask cluster, with the outputs mirroring the input tree and a report (the run itself:
``batch/run.py``)."""

from __future__ import annotations

import argparse

from splinesynth.cli.options import add_import_options, import_options


def add_batch_parser(subparsers) -> None:
    """The ``batch`` subcommand."""
    p = subparsers.add_parser(
        "batch",
        help="synthesize every design (*.dxf, *.stl, *.obj, *.ply, *.off) under a folder",
        description="Synthesize every design under DIR (recursively) and write the outputs, mirroring "
        "the tree, plus summary.csv, summary.json and index.html into OUTDIR. Settings per "
        "design: its sidecar TOML, else the nearest splinesynth.toml above it (up to DIR), "
        "else the defaults. Exit status 0 when the batch ran, also if designs failed.",
    )
    p.add_argument("dir", metavar="DIR", help="folder of designs")
    p.add_argument("-o", "--output", metavar="OUTDIR", required=True, help="folder for outputs and reports")
    p.add_argument("--jobs", "-j", type=int, metavar="N", help="worker processes (default: one per core)")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786 (needs splinesynth[dask])",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="skip designs whose input, settings and options are unchanged and whose outputs exist",
    )
    p.add_argument(
        "--formats",
        metavar="LIST",
        help="comma-separated output formats (default: dxf,json,png,rrd, png if available); stl/obj: a curve's tube, "
        "for the designs whose settings set [cost] tube_diameter (the others fail; none: refused), a surface's mesh",
    )
    p.add_argument("--timeout", type=float, metavar="S", help="seconds per design before it is stopped and failed")
    add_import_options(p)  # applied to every design, and part of its settings hash (--resume)
    p.set_defaults(func=run_batch)


def run_batch(args: argparse.Namespace) -> int:
    """The command: the options handed to ``batch.run.run_batch``."""
    from splinesynth.batch.run import parse_formats
    from splinesynth.batch.run import run_batch as run

    return run(
        args.dir,
        args.output,
        jobs=args.jobs,
        scheduler=args.scheduler,
        resume=args.resume,
        formats=parse_formats(args.formats),
        timeout=args.timeout,
        import_options=import_options(args),
    )
