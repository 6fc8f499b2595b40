"""Open a run log in the rerun viewer bundled with rerun-sdk, bound to 127.0.0.1 (the viewer's own
default is 0.0.0.0). The viewer is a separate executable: nothing here imports rerun.

Without a display (no $DISPLAY or $WAYLAND_DISPLAY on Linux) the native viewer cannot open a
window: ``view`` then says so in one line and exits 2; ``view --web`` serves rerun's web viewer
and the recording over HTTP instead (``rerun --serve-web``), for a browser on this machine or
through an SSH tunnel."""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path
from urllib.parse import quote

from splinesynth.errors import InputError

DEFAULT_BIND = "127.0.0.1"
WEB_VIEWER_PORT = 9090  # rerun's default port of the web viewer's HTTP server
GRPC_PORT = 9876  # rerun's default port of the gRPC server the web viewer reads the recording from
EXIT_NO_VIEWER = 2


def has_display(environ: dict[str, str] | None = None) -> bool:
    """Whether a native window can open: on Linux and the BSDs an X11 or Wayland display must be
    named in the environment; macOS and Windows always have one."""
    environ = dict(os.environ) if environ is None else environ
    if not sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        return True
    return bool(environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"))


def web_url(bind: str = DEFAULT_BIND, web_port: int = WEB_VIEWER_PORT, grpc_port: int = GRPC_PORT) -> str:
    """The address that opens the web viewer on the recording served by :func:`web_viewer_args`."""
    host = "127.0.0.1" if bind in ("0.0.0.0", "::") else bind
    return f"http://{host}:{web_port}/?url=" + quote(f"rerun+http://{host}:{grpc_port}/proxy", safe="")


def rerun_command() -> list[str]:
    """The viewer executable of this environment: the binary rerun-sdk ships (``rerun_cli/rerun``;
    the ``rerun`` script beside the interpreter only starts it as a child, which a signal to the
    script would not stop), else ``rerun`` beside the Python interpreter or on PATH, else
    ``python -m rerun``."""
    import importlib.util

    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        binary = Path(spec.origin).with_name("rerun.exe" if sys.platform.startswith("win") else "rerun")
        if binary.is_file() and os.access(binary, os.X_OK):
            return [str(binary)]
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


def web_viewer_args(
    path: str | Path, bind: str = DEFAULT_BIND, *, web_port: int = WEB_VIEWER_PORT, port: int | None = None
) -> list[str]:
    """The command line that serves ``path`` to rerun's web viewer: its HTTP server on
    ``web_port`` and the gRPC server holding the recording on ``port`` (rerun's default 9876),
    both bound to ``bind``; no browser is started."""
    args = [*rerun_command(), "--serve-web", "--bind", bind, "--web-viewer-port", str(web_port)]
    if port is not None:
        args += ["--port", str(port)]
    return [*args, str(path)]


def no_display_message(path: str | Path, web_port: int = WEB_VIEWER_PORT) -> str:
    """The one line ``view`` prints instead of starting a viewer that cannot open a window."""
    return (
        f"splinesynth: no display: use splinesynth view --web {path} to serve the viewer on http://127.0.0.1:{web_port}"
    )


def view(
    path: str | Path,
    bind: str = DEFAULT_BIND,
    *,
    port: int | None = None,
    screenshot: str | Path | None = None,
    web: bool = False,
    web_port: int = WEB_VIEWER_PORT,
) -> int:
    """Open ``path`` (an .rrd file) in the viewer and wait until it is closed; returns its exit
    status (EXIT_NO_VIEWER, after one line on stderr, when there is no display for it). With
    ``web`` serve it to the web viewer until interrupted (Ctrl-C: status 0)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: run log not found (write one with `splinesynth synth ... --rrd {path}`)")
    if web:
        print(f"serving {path} to the web viewer: open {web_url(bind, web_port, port or GRPC_PORT)} (Ctrl-C stops)")
        try:
            return subprocess.run(web_viewer_args(path, bind, web_port=web_port, port=port), check=False).returncode
        except KeyboardInterrupt:
            return 0
    if screenshot is None and not has_display():
        print(no_display_message(path, web_port), file=sys.stderr)
        return EXIT_NO_VIEWER
    command = viewer_args(path, bind, port=port, screenshot=screenshot)
    if screenshot is None:
        return subprocess.run(command, check=False).returncode
    done = subprocess.run(command, check=False, capture_output=True, text=True)
    if done.returncode != 0:  # a panic without a GPU driver: one line, not rerun's backtrace
        reason = next((line.strip() for line in done.stderr.splitlines() if "panicked" in line or "rror" in line), "")
        print(
            f"splinesynth: error: {path}: the viewer could not render {screenshot} (status {done.returncode})"
            + (f": {reason[:200]}" if reason else "")
            + "; it needs a Vulkan driver (e.g. mesa-vulkan-drivers)",
            file=sys.stderr,
        )
    return done.returncode


def add_view_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``view`` subcommand: ``splinesynth view RUN.rrd [--web] [--bind ADDR] [--port N] [--screenshot PNG]``."""
    parser = subparsers.add_parser(
        "view",
        help="open a run log (.rrd) in the rerun viewer",
        description="Open a run log in the rerun viewer, bound to 127.0.0.1. Without a display "
        "(no $DISPLAY or $WAYLAND_DISPLAY) use --web: it serves the web viewer for a browser.",
    )
    parser.add_argument("run", type=Path, metavar="RUN.rrd", help="the run log a synth run wrote")
    parser.add_argument("--bind", default=DEFAULT_BIND, help="address the viewer listens on (default: %(default)s)")
    parser.add_argument("--port", type=int, default=None, help="viewer (gRPC) port (rerun's default: 9876)")
    parser.add_argument(
        "--web",
        action="store_true",
        help="serve rerun's web viewer with the recording over HTTP (no display needed); open the address it prints",
    )
    parser.add_argument(
        "--web-port",
        type=int,
        default=WEB_VIEWER_PORT,
        metavar="N",
        help="HTTP port of the web viewer (default: %(default)s)",
    )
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
    return view(args.run, args.bind, port=args.port, screenshot=args.screenshot, web=args.web, web_port=args.web_port)
