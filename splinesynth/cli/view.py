"""Open a run log in the rerun viewer bundled with rerun-sdk, bound to 127.0.0.1 (the viewer's own
default is 0.0.0.0). The viewer is a separate executable: nothing here imports rerun."""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

from splinesynth.errors import InputError

DEFAULT_BIND = "127.0.0.1"


def rerun_command() -> list[str]:
    """The viewer executable of this environment: ``rerun`` beside the Python interpreter, else
    ``python -m rerun``."""
    beside = Path(sys.executable).with_name("rerun")
    if beside.is_file():
        return [str(beside)]
    found = shutil.which("rerun")
    return [found] if found else [sys.executable, "-m", "rerun"]


def viewer_args(
    path: str | Path,
    bind: str = DEFAULT_BIND,
    *,
    port: int | None = None,
    screenshot: str | Path | None = None,
    window_size: str = "1280x720",
) -> list[str]:
    """The command line that opens ``path``; with ``screenshot`` the viewer renders headless,
    writes the PNG and quits."""
    args = [*rerun_command(), "--bind", bind]
    if port is not None:
        args += ["--port", str(port)]
    if screenshot is not None:
        args += ["--headless", "--window-size", window_size, "--screenshot-to", str(screenshot)]
    return [*args, str(path)]


def view(
    path: str | Path, bind: str = DEFAULT_BIND, *, port: int | None = None, screenshot: str | Path | None = None
) -> int:
    """Open ``path`` (an .rrd file) in the viewer and wait until it is closed; returns its exit status."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: run log not found (write one with `splinesynth synth ... --rrd {path}`)")
    return subprocess.run(viewer_args(path, bind, port=port, screenshot=screenshot), check=False).returncode


def add_view_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``view`` subcommand: ``splinesynth view RUN.rrd [--bind ADDR] [--port N] [--screenshot PNG]``."""
    parser = subparsers.add_parser(
        "view",
        help="open a run log (.rrd) in the rerun viewer",
        description="Open a run log in the rerun viewer, bound to 127.0.0.1.",
    )
    parser.add_argument("run", type=Path, metavar="RUN.rrd", help="the run log a synth run wrote")
    parser.add_argument("--bind", default=DEFAULT_BIND, help="address the viewer listens on (default: %(default)s)")
    parser.add_argument("--port", type=int, default=None, help="viewer port (rerun's default: 9876)")
    parser.add_argument(
        "--screenshot",
        type=Path,
        default=None,
        metavar="PNG",
        help="render headless, save a screenshot and quit (needs a Vulkan driver, e.g. mesa)",
    )
    parser.set_defaults(func=run_view)
    return parser


def run_view(args: argparse.Namespace) -> int:
    """Handler of the ``view`` subcommand."""
    return view(args.run, args.bind, port=args.port, screenshot=args.screenshot)
