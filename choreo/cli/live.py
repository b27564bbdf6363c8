"""``choreo live``: a dancer that dances to the music as it plays (a file, raw PCM on stdin, or the mic)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..errors import AudioError, ChoreoError, OutputError
from ._common import Force, ModelOpt, Quiet, Seed, Terminated, _die_by, command, console, escape, print_paths


@command("live")
def live(
    source: Annotated[str, typer.Argument(metavar="INPUT", help="An audio file, - (raw f32le PCM on stdin, at --rate) or mic (the default input device).", show_default=False)],
    style: Annotated[Optional[str], typer.Option("--style", "-S", help="A style name (see `choreo styles`) or a style .json file.")] = None,
    mix: Annotated[Optional[str], typer.Option("--mix", help='A blend of styles, e.g. "popping=0.7,locking=0.3".')] = None,
    serve: Annotated[bool, typer.Option("--serve", help="Draw the dancer live on a local web page (printed: open it in a browser).")] = False,
    port: Annotated[int, typer.Option("--port", min=0, max=65535, help="The web page's port (0: any free one).")] = 8765,
    host: Annotated[str, typer.Option("--host", help="The address the page listens on. Anything but 127.0.0.1 lets other machines see it.")] = "127.0.0.1",
    osc: Annotated[Optional[str], typer.Option("--osc", metavar="HOST:PORT", help="Send every frame's joints as OSC messages (see the README for the address space).")] = None,
    record: Annotated[Optional[Path], typer.Option("--record", metavar="DANCE.npy", help="Keep the dance as danced (.npy + .json; + .wav of the audio for a stream or the mic): `choreo render DANCE.npy` makes its video.")] = None,
    rate: Annotated[int, typer.Option("--rate", min=8000, max=192000, help="Sample rate of stdin PCM and of the mic.")] = 22050,
    pace: Annotated[str, typer.Option("--pace", help="A file: real (in real time; played through the sound device when there is one) or fast (as fast as it can, still strictly causal: for tests and benchmarks).")] = "real",
    seconds: Annotated[Optional[float], typer.Option("--seconds", min=0.1, help="Stop after this many seconds of music.")] = None,
    no_play: Annotated[bool, typer.Option("--no-play", help="Do not play a file through the sound device (pace it silently).")] = False,
    spread: Annotated[float, typer.Option("--spread", help="How far from the style's mean to sample: 0 = the mean, 1 = as varied as the coach clips.")] = 1.0,
    style_strength: Annotated[float, typer.Option("--style-strength", help="How much the style steers the dance (0 = ignore it, 1 = default).")] = 1.0,
    model: ModelOpt = "default",
    seed: Seed = None,
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Dance to the music as it plays: a new dance, chosen move by move from what has been heard so far.

    The beat is tracked live (it locks on within a few seconds and follows tempo changes); each move
    starts on a predicted beat. Show it with --serve (a web page), --osc (TouchDesigner, Resolume...),
    or keep it with --record. In a terminal: n/p change the style, m takes it a quarter of the way to
    the next one (a mix), +/- its strength, q (or Ctrl-C) stops.

    Examples:

      choreo live song.mp3 --style locking --serve

      ffmpeg -re -i set.mp3 -f f32le -ac 1 -ar 22050 - | choreo live - --style house --osc 127.0.0.1:9000

      choreo live mic --style popping --serve --record tonight.npy

      choreo live song.wav --style waltz --pace fast --record waltz.npy && choreo render waltz.npy
    """
    from .. import api
    from .generate import _checked_styles

    if not style and mix is None:
        raise ChoreoError("give --style NAME|FILE or --mix \"a=0.7,b=0.3\" (see `choreo styles`)")
    if style and mix is not None:
        raise ChoreoError("give --style or --mix, not both")
    if not serve and osc is None and record is None:
        raise ChoreoError("nothing to show the dance on: give --serve (a web page), --osc HOST:PORT or --record DANCE.npy")
    if pace not in ("real", "fast"):
        raise ChoreoError(f"--pace {pace!r}: expected real or fast")
    if not (0 <= spread < math.inf) or not (0 <= style_strength < math.inf):
        raise ChoreoError("--spread and --style-strength must be finite numbers >= 0")
    if source not in ("-", "mic") and not Path(source).exists():
        raise AudioError(f"{source}: no such file (INPUT is an audio file, - for stdin PCM, or mic)")
    if source == "mic" and pace == "fast":
        raise ChoreoError("--pace fast is for a file or stdin: the mic plays at its own pace")
    if record is not None:
        from ..outputs import check_target

        if record.suffix.lower() != ".npy":
            raise OutputError(f"--record {record}: a dance is written as .npy (its .json goes beside it)")
        targets = [record, record.with_suffix(".json")] + ([record.with_suffix(".wav")] if source in ("-", "mic") else [])
        for target in targets:
            check_target(target, force)
    osc_target = None
    if osc is not None:
        from ..live.osc import parse_target

        osc_target = parse_target(osc)
    specs = _checked_styles(api, [style] if style else None, mix, model, quiet)
    spec = specs[0][0]

    from ..live.dancer import LiveDancer
    from ..live.session import KEYS_HELP, Session
    from ..live.sources import open_source

    audio = open_source(source, sr=rate, pace=pace, play=not no_play)
    dancer = LiveDancer(api.load_model(model), spec, sr=audio.sr, seed=seed, spread=spread, strength=style_strength)
    styles = list(getattr(getattr(dancer.model, "bank", None), "styles", []))
    sinks, page, stopped = [], None, None
    try:
        if serve:
            from ..live.serve import PageServer, is_public

            if is_public(host) and not quiet:
                console.print(f"[yellow]warning:[/] --host {escape(host)}: the page is open to other machines on the network", soft_wrap=True)
            page = PageServer(host=host, port=port, styles=styles, on_control=dancer.control)
            page.start()
            sinks.append(page)
            if not quiet:
                console.print(f"dancing on [bold]{escape(page.url)}[/] (open it in a browser)", soft_wrap=True)
        if osc_target is not None:
            from ..live.osc import OscSender

            sinks.append(OscSender(*osc_target))
        interactive = console.is_terminal and not quiet
        if interactive and source != "-":
            console.print(f"[dim]{KEYS_HELP}[/]")
        def show(text: str) -> None:  # the status line, rewritten in place
            console.file.write("\r" + text + "\x1b[K")
            console.file.flush()

        status = show if interactive else None
        session = Session(dancer, audio, sinks, seconds=seconds, keys=interactive and source != "-", on_status=status, styles=styles)
        try:
            summary = session.run()
        except Terminated as exc:  # Ctrl-C is how a live run stops: the dance so far is still kept
            stopped, summary = exc, session.summary()
        if interactive:
            console.file.write("\n")
        if record is not None and session.poses:
            written = session.record(record, force, song=None if source in ("-", "mic") else Path(source))
            if quiet:
                print_paths([written[-1]])
            else:
                console.print(f"wrote [bold]{escape(str(record))}[/] ({summary['seconds']:.1f} s; render it: choreo render {escape(str(record))})", soft_wrap=True)
        if not quiet:
            console.print(f"{'stopped: ' if stopped is not None else ''}danced {summary['seconds']:.1f} s; latency p95 {summary['latency_p95_ms']:.1f} ms; "
                          f"tempo {dancer.last.tempo if dancer.last is not None else 0:.1f} BPM", soft_wrap=True)
    finally:
        for sink in sinks:
            close = getattr(sink, "stop", None) or getattr(sink, "close", None)
            if close is not None:
                close()
    if stopped is not None:  # stopped by a signal: it ends by that signal, so a script running it stops too
        raise _die_by(stopped.signum)
