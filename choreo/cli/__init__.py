"""The ``choreo`` command line: a thin layer over the Python API in :mod:`choreo`.

Each submodule registers its commands on the shared typer ``app``.
"""

from __future__ import annotations

import os
import signal
import sys
from typing import Annotated


def _signal_while_starting(signum, frame) -> None:
    """Ctrl-C, SIGTERM or SIGHUP while the program is still importing its libraries (a second or more on a
    busy machine): one line and the end by that signal, not a KeyboardInterrupt traceback from numpy's
    import. The command's own handlers take over once it runs."""
    with __import__("contextlib").suppress(Exception):
        sys.stderr.write("choreo: interrupted while starting; nothing was written\n")
        sys.stderr.flush()
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)
    os._exit(128 + signum)


# Only as the program (the `choreo` script, or `python -m choreo.cli`, whose argv[0] is "-m" meanwhile), never
# when a test or a user's code imports the package.
if sys.argv and (sys.argv[0] == "-m" or os.path.basename(sys.argv[0]) == "choreo"):
    for _name in ("SIGINT", "SIGTERM", "SIGHUP"):
        if hasattr(signal, _name) and signal.getsignal(getattr(signal, _name)) is not signal.SIG_IGN:
            signal.signal(getattr(signal, _name), _signal_while_starting)

# One thread per math-library pool (OpenMP, OpenBLAS, MKL, hence torch too), unless the environment says
# otherwise: the commands spread their own work over the cores (the video's parts, ffmpeg, a second process
# for the music), and a 2-thread BLAS pool on top of that made `generate --render` slower, not faster.
# Set before numpy or torch is imported; `OMP_NUM_THREADS=2 choreo ...` or `train --threads` override it.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import typer

from .. import __version__
from ._common import app, out


def _version(value: bool) -> None:
    if value:
        out.print(f"choreo {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool, typer.Option("--version", "-V", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    """choreo writes new 2D skeleton dances that move to your music, in the style you name.

    Typical use:  choreo generate song.mp3 --style locking --render
    """


# Registering the commands (the order of `choreo --help` is _common.COMMAND_ORDER, not this one).
from . import extract, render, train, styles, models, generate, evaluate, export, live  # noqa: E402, F401, I001

_REGISTERED = (extract, render, train, styles, models, generate, evaluate, export, live)

__all__ = ["app"]
