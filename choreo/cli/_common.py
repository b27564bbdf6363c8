"""The typer app, shared option aliases and the one place where errors become messages.

Every command module registers itself with ``@command()``; the wrapper turns a
:class:`~choreo.errors.ChoreoError` into one red line on stderr and exit code 1, so no user ever
sees a traceback for bad input. Set ``CHOREO_DEBUG=1`` to get the traceback of an unexpected error.
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import os
import signal
import threading
from pathlib import Path
from typing import Annotated, Callable, Iterator, Optional

import typer
from rich.console import Console
from typer.core import TyperCommand, TyperGroup

from ..errors import ChoreoError
from ..messages import clean, describe_failure, safe, strip_controls

# Every command module prints file-derived text through this ``escape``: rich's markup escape plus the
# removal of control characters, so a song named "\x1b]0;pwned\x07.wav" cannot retitle the terminal.
escape = safe

# click's UsageError (typer vendors click in some versions, so find it from an exported subclass).
_UsageError = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")


@contextlib.contextmanager
def _one_line_usage_errors() -> Iterator[None]:
    """A usage error (missing argument, ``-n -1``, unknown option) -> one red line and exit 1, like any
    other bad input, instead of click's boxed usage message and exit 2."""
    try:
        yield
    except _UsageError as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":  # `choreo` alone: click prints the help
            raise
        ctx = getattr(exc, "ctx", None)
        hint = f" (see `{ctx.command_path} --help`)" if ctx is not None else ""
        message = exc.format_message().replace("Value error, ", "")  # pydantic-style wording of some typer versions
        raise fail(message.rstrip(".") + hint) from None


# The order of `choreo --help`: by how often a user needs each command (the import order of the command
# modules does not matter); a command not named here comes after these, in the order it was registered.
COMMAND_ORDER = (
    "generate", "render", "styles", "models", "fit-style", "live", "extract", "export", "evaluate",
    "sample-style", "inspect-styles", "train",
)


class _PlainHelp:
    """Help as command lines are usually written: a flag (``--render``) shows no type, where typer shows
    ``<bool>`` as if it took a value (and ``--render true`` then makes "true" a song); arguments are
    ``SONGS...`` and ``[STYLES]...`` in the usage line, not ``{songs}...``."""

    def get_params(self, ctx):
        params = super().get_params(ctx)
        for param in params:
            if getattr(param, "is_flag", False) and param.metavar is None:
                param.metavar = ""  # typer's help prints the metavar, when there is one, instead of the type
        return params

    def collect_usage_pieces(self, ctx):
        pieces = [self.options_metavar] if self.options_metavar else []
        for param in self.get_params(ctx):
            if param.param_type_name != "argument":
                pieces.extend(param.get_usage_pieces(ctx))
                continue
            name = (param.metavar or param.name or "").upper()
            pieces.append((name if param.required else f"[{name}]") + ("..." if param.nargs != 1 else ""))
        return pieces


def _refuse_empty(args: list, flags: frozenset = frozenset()) -> None:
    """An empty value (``--name ""``, ``-o ""``, a song ``""``) is refused in one line: click makes an
    empty path the current folder (``extract ""`` read every clip under it) and an empty name was quietly
    replaced by a default; neither is what the user meant."""
    for k, arg in enumerate(args):
        if arg == "--":
            return
        if arg == "" or (arg.startswith("--") and arg.endswith("=")):
            before = args[k - 1] if k else ""
            option = arg[:-1] if arg else (before if before.startswith("-") and before not in flags else None)
            what = f"{option} is empty" if option else 'an argument is empty ("")'
            raise fail(f"{what}: give a value{', or leave ' + option + ' out' if option else ''}")


class _Command(_PlainHelp, TyperCommand):
    def parse_args(self, ctx, args):
        _refuse_empty(list(args), frozenset(o for p in self.params if getattr(p, "is_flag", False) for o in p.opts + p.secondary_opts))
        return super().parse_args(ctx, args)


class _Group(_PlainHelp, TyperGroup):
    def collect_usage_pieces(self, ctx):
        return TyperGroup.collect_usage_pieces(self, ctx)  # "[OPTIONS] COMMAND [ARGS]...", as typer writes it

    def list_commands(self, ctx):
        names = list(super().list_commands(ctx))
        rank = {name: i for i, name in enumerate(COMMAND_ORDER)}
        return sorted(names, key=lambda name: (rank.get(name, len(rank)), names.index(name)))

    def parse_args(self, ctx, args):
        with _one_line_usage_errors():
            return super().parse_args(ctx, args)

    def invoke(self, ctx):
        with _one_line_usage_errors():
            return super().invoke(ctx)


def _signal_while_exiting(signum, frame) -> None:
    """Ctrl-C, SIGTERM or SIGHUP once the command is over, while Python and its libraries shut down (torch's
    and multiprocessing's atexit work): one line, then the end by that signal, instead of a KeyboardInterrupt
    traceback from an atexit callback, or a silent death."""
    import sys

    with contextlib.suppress(Exception):
        sys.stdout.flush()
    with contextlib.suppress(Exception):
        sys.stderr.write(f"choreo: {_SIGNAL_WORDS.get(signum, 'terminated')} while exiting; the command had "
                         "already finished (what it said it wrote is whole)\n")
        sys.stderr.flush()
    with contextlib.suppress(OSError, ValueError):
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)
    os._exit(128 + signum)


class _App(typer.Typer):
    """The ``choreo`` program (``app()``, as its console script and ``python -m choreo.cli`` call it): once
    the command is over, an ending signal during the interpreter's exit is :func:`_signal_while_exiting`.
    (A test's CliRunner runs the command, not this, and keeps its process's handlers.)"""

    def __call__(self, *args, **kwargs):
        try:
            return super().__call__(*args, **kwargs)
        finally:
            if not os.environ.get("CHOREO_DEBUG"):  # nor one while the interpreter shuts down (a ResourceWarning)
                import warnings

                warnings.simplefilter("ignore")
            if threading.current_thread() is threading.main_thread():
                for sig in _ENDING_SIGNALS:
                    if signal.getsignal(sig) is not signal.SIG_IGN:
                        signal.signal(sig, _signal_while_exiting)


app = _App(
    cls=_Group,
    name="choreo",
    help="Music-to-dance choreography: give it a song and a dance style, get a new 2D skeleton dance.\n\n"
    "Typical use:  choreo generate song.mp3 --style locking --render",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode="rich",
    context_settings={"help_option_names": ["-h", "--help"]},
    pretty_exceptions_enable=False,
)

class _SafeConsole(Console):
    """A rich console that never passes a control character of the text it is given to the terminal: every
    string printed, and every string cell of a table, loses its escape sequences before rich renders it
    (rich's own colours are added after). With :data:`escape` for markup, no file name or style
    description can drive the terminal."""

    def render_str(self, text: str, **kwargs):
        return super().render_str(strip_controls(text), **kwargs)


console = _SafeConsole(stderr=True, highlight=False)
out = _SafeConsole(highlight=False)  # stdout: tables and results that scripts may capture


def fail(message: str, code: int = 1) -> typer.Exit:
    """Print one red error line on stderr and return the Exit to raise."""
    console.print(f"[bold red]error:[/] {escape(message)}", soft_wrap=True)  # escape: markup and control characters
    return typer.Exit(code)


def reflow_help(doc: Optional[str]) -> Optional[str]:
    """A docstring as command help that wraps to the terminal: the lines of a prose paragraph are joined
    (typer's rich mode keeps every source line break, so hard-wrapped docstrings come out ragged);
    paragraphs holding indented lines (examples) keep their lines."""
    if not doc:
        return doc
    paragraphs = inspect.cleandoc(doc).split("\n\n")
    flowed = []
    for paragraph in paragraphs:
        lines = paragraph.splitlines()
        flowed.append(paragraph if any(line.startswith(" ") for line in lines) else " ".join(line.strip() for line in lines))
    return "\n\n".join(flowed)


def first_run_note(quiet: bool) -> bool:
    """Say (unless ``quiet``) that numba compiles librosa's kernels, when they are not cached yet; True then."""
    from ..audio import numba_cache

    note = numba_cache.first_run_note()
    if note and not quiet:
        console.print(f"[dim]note:[/] {escape(note)}", soft_wrap=True)
    return note is not None


class Terminated(KeyboardInterrupt):
    """Ctrl-C (SIGINT), SIGTERM or SIGHUP (the terminal closed), raised where the program is, so every
    ``finally`` and temp-file cleanup runs. ``signum`` is the signal: once the cleanup is done, the
    command ends *by* that signal (see :func:`_die_by`), so the shell or script that ran it stops too."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(signum)
        self.signum = signum


_ENDING_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


def _while_cleaning_up(signum, frame) -> None:
    """A second ending signal while the first one's cleanup runs (a terminal's Ctrl-C reaches every process
    of the group, and a script may forward it as well): the cleanup is not broken off by it."""


def _on_signal(signum, frame) -> None:
    for sig in _ENDING_SIGNALS:
        if signal.getsignal(sig) is _on_signal:
            signal.signal(sig, _while_cleaning_up)
    raise Terminated(signum)


@contextlib.contextmanager
def _signals_as_interrupt() -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP raise :class:`Terminated` in the main thread. A signal that this process
    was started with ignored stays ignored (``nohup``, or a shell's ``&`` that ignores Ctrl-C)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {}
    for sig in _ENDING_SIGNALS:
        if signal.getsignal(sig) is not signal.SIG_IGN:
            previous[sig] = signal.signal(sig, _on_signal)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            if signal.getsignal(sig) in (_on_signal, _while_cleaning_up):
                signal.signal(sig, handler)


def _die_by(signum: int) -> typer.Exit:
    """End this process by ``signum`` (the default action, as if it had never been caught), so that a shell
    sees "killed by SIGINT" and stops its script or loop instead of going on to the next command; only
    where that does not end the process, the Exit with the shell's code for it, 128 + the signal."""
    import sys

    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    with contextlib.suppress(OSError, ValueError):
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)
    return typer.Exit(128 + signum)


_SIGNAL_WORDS = {getattr(signal, "SIGINT", -1): "interrupted", getattr(signal, "SIGHUP", -1): "the terminal closed"}


@contextlib.contextmanager
def _private_temporaries() -> Iterator[None]:
    """This command's temporaries in its own TMPDIR folder (see :func:`choreo.outputs.private_tempdir`)."""
    from ..outputs import private_tempdir

    with private_tempdir():
        yield


@contextlib.contextmanager
def _no_raw_warnings() -> Iterator[None]:
    """No raw Python warning (numpy's RuntimeWarning, ComplexWarning, a library's DeprecationWarning)
    reaches the user's terminal: what a user must know is said in choreo's own words. CHOREO_DEBUG=1
    shows them."""
    import warnings

    if os.environ.get("CHOREO_DEBUG"):
        yield
        return
    saved = os.environ.get("PYTHONWARNINGS")
    os.environ["PYTHONWARNINGS"] = "ignore"  # a Python started meanwhile (a spawned helper, multiprocessing's tracker)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        if saved is None:
            os.environ.pop("PYTHONWARNINGS", None)
        else:
            os.environ["PYTHONWARNINGS"] = saved


@contextlib.contextmanager
def each_input(failures: list, name) -> Iterator[None]:
    """The batch runner's guard around one input: whatever goes wrong with it (a ChoreoError, a full disk,
    a file name too long, a RecursionError from a deep file, anything unforeseen) becomes that input's own
    listed failure, ``(name, one line)``, and the batch goes on. Signals and exits still end the batch."""
    try:
        yield
    except (KeyboardInterrupt, typer.Exit, typer.Abort, SystemExit):
        raise
    except Exception as exc:  # noqa: BLE001 - every per-input failure is listed, never a traceback
        if os.environ.get("CHOREO_DEBUG") and not isinstance(exc, ChoreoError):
            raise
        failures.append((str(name), describe_failure(exc, name)))


def command(*args, **kwargs) -> Callable:
    """``@app.command`` plus the error boundary (and help that wraps to the terminal)."""

    def decorate(func: Callable) -> Callable:
        kwargs.setdefault("help", reflow_help(func.__doc__))
        kwargs.setdefault("cls", _Command)

        @functools.wraps(func)
        def wrapper(*a, **kw):
            from .. import cache_entry

            quiet = bool(kw.get("quiet"))
            cache_entry.note_sink = None if quiet else (
                lambda text: console.print(f"[dim]note:[/] {escape(text)}", soft_wrap=True))
            try:
                with _signals_as_interrupt(), _private_temporaries(), _no_raw_warnings():
                    return func(*a, **kw)
            except ChoreoError as exc:
                raise fail(str(exc)) from None
            except Terminated as exc:  # a real signal: cleaned up; now end by it
                what = _SIGNAL_WORDS.get(exc.signum, "terminated")
                fail(f"{what} (nothing half-written was left behind)")
                raise _die_by(exc.signum) from None
            except KeyboardInterrupt:  # raised by code, not by a signal
                raise fail("interrupted (nothing half-written was left behind)", 130) from None
            except (typer.Exit, typer.Abort, SystemExit):
                raise
            except Exception as exc:  # noqa: BLE001 - the last line of defence against tracebacks
                if os.environ.get("CHOREO_DEBUG"):
                    raise
                raise fail(describe_failure(exc)) from None

        return app.command(*args, **kwargs)(wrapper)

    return decorate


def short_path(path) -> str:
    """A path for people to read: the home folder as ``~`` (``~/.config/choreo/styles``)."""
    path, home = Path(path), Path.home()
    try:
        return str(Path("~") / path.relative_to(home)) if path != home else "~"
    except ValueError:
        return str(path)


def print_paths(paths) -> None:
    """The files written, one path a line on stdout, as they are (no markup, never wrapped): what a script
    reads. ``render`` and ``export`` always print them; the other commands with --quiet (else a "wrote" line
    on stderr says it for people)."""
    import sys

    from rich.file_proxy import FileProxy

    stream = sys.stdout
    if isinstance(stream, FileProxy) and not stream.rich_proxied_file.isatty():
        # A progress bar on the terminal (stderr) redirects stdout above itself, on stderr: a script's
        # `choreo export ... > paths.txt` would get nothing. Lines for a file or pipe go to it.
        stream = stream.rich_proxied_file
    tty = stream.isatty() if hasattr(stream, "isatty") else False
    for path in paths:  # raw for a script (it needs the real name), without control characters on a terminal
        stream.write(f"{clean(path) if tty else path}\n")
    stream.flush()


# Option aliases shared by the commands, so every command spells them the same way.
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="For scripts: no progress bars, notes or warnings; only the paths written, one a line on stdout (errors still go to stderr).")]
Force = Annotated[bool, typer.Option("--force", "-f", help="Overwrite output files that already exist.")]
Seed = Annotated[
    Optional[int], typer.Option("--seed", "-s", min=0, help="Random seed: the same seed gives the same result. Default: a fresh one each run.")
]
OutDir = Annotated[
    Optional[Path], typer.Option("--out-dir", "-o", help="Folder for the outputs (default: the current folder).")
]
ModelOpt = Annotated[
    str, typer.Option("--model", "-m", help="A shipped model name (`choreo models` lists them and marks the default), a .pt model file or a training run folder.")
]


def progress(quiet: bool = False, transient: bool = False):
    """A rich progress bar on stderr, silent when ``quiet``; a ``transient`` one also when stderr is not a
    terminal (a log or a pipe: it would leave an empty line where it was)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        disable=quiet or (transient and not console.is_terminal),
        transient=transient,
    )


def failure_line(name: str, reason: str) -> str:
    """``name: reason``, without saying the name twice when the reason already starts with it."""
    return reason if reason.startswith(f"{name}: ") or reason.startswith(f"{name} ") else f"{name}: {reason}"


def report_batch(failures: list[tuple[str, str]], total: int, what: str = "file") -> None:
    """End of a batch: list the failures (one line each) and exit 1 if there were any.

    A batch of one that failed is just that one error line.
    """
    if not failures:
        return
    if total == 1 and len(failures) == 1:
        raise fail(failure_line(*failures[0]))
    console.print(f"[bold red]{len(failures)} of {total} {what}(s) failed:[/]")
    for name, reason in failures:
        console.print(f"  [red]-[/] {escape(failure_line(name, reason))}", soft_wrap=True)
    raise typer.Exit(1)
