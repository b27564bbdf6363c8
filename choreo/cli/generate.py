"""``choreo generate``: a new dance for each song, in a style."""

from __future__ import annotations

import contextlib
import math
from pathlib import Path
from typing import Annotated, List, Optional

import typer

from ..errors import ChoreoError, OutputError
from ._common import Force, ModelOpt, Quiet, command, console, each_input, escape, first_run_note, print_paths, progress, report_batch


# -o names a file when it ends like one; anything else is a folder (which may have a dot in its name).
_FILE_SUFFIXES = frozenset({".json", ".mp4", ".npz", ".png", ".wav", ".mp3", ".txt"})


def _outputs(song: Path, label: str, out: Optional[Path], n_songs: int, render: bool) -> tuple[Path, Optional[Path]]:
    stem = song.name[: -len(".music.npz")] if song.name.endswith(".music.npz") else song.stem
    if out is not None and out.suffix.lower() in _FILE_SUFFIXES and not out.is_dir():
        raise OutputError(f"-o {out}: give a folder, or a .npy file name for one song (the .json and .mp4 go beside it)")
    if out is not None and out.suffix == ".npy":
        if n_songs > 1:
            raise OutputError(f"-o {out}: one file name for {n_songs} songs; give a folder instead")
        npy = out
    else:
        npy = (out or Path(".")) / f"{stem}.{label}.npy"
    return npy, (npy.with_suffix(".mp4") if render else None)


def _style_specs(styles: Optional[List[str]], mix: Optional[str]) -> list[str]:
    """``--style a --style b,c`` (and ``--mix``) -> one spec per dance: names, files, or a mix string."""
    specs: list[str] = []
    for text in styles or []:
        parts = [text] if "=" in text or Path(text).is_file() else [p.strip() for p in text.split(",")]
        if any(not p for p in parts):
            raise ChoreoError(f"--style {text!r}: empty style name (stray comma?)")
        specs.extend(parts)
    if mix is not None:
        specs.append(mix)
    seen = set()
    for spec in specs:
        if spec in seen:
            raise ChoreoError(f"style {spec!r} is given twice")
        seen.add(spec)
    return specs


def _mix_note(pairs) -> Optional[str]:
    """Say how mix weights that do not sum to 1 were renormalised (None when they already do)."""
    total = sum(w for _, w in pairs)
    if abs(total - 1.0) <= 1e-6:
        return None
    shares = ", ".join(f"{name} {w / total:.0%}" for name, w in pairs)
    return f"--mix weights sum to {total:g}, not 1: renormalised to {shares}"


@command("generate")
def generate_command(
    songs: Annotated[List[Path], typer.Argument(help="Song files (wav, mp3, flac, ogg, m4a, ...) or .music.npz from `choreo extract`.", show_default=False)],
    style: Annotated[Optional[List[str]], typer.Option("--style", "-S", help="A style name (see `choreo styles`; case and '-' do not matter) or a style .json file. Repeat it, or give a comma list, for several styles: each song's music is read once for all of them.")] = None,
    mix: Annotated[Optional[str], typer.Option("--mix", help='Blend styles in attention-weight space, e.g. "popping=0.7,locking=0.3" (weights are renormalised to sum 1).')] = None,
    spread: Annotated[float, typer.Option("--spread", help="How far from the style's mean to sample: 0 = the mean, 1 = as varied as the coach clips.")] = 1.0,
    style_strength: Annotated[float, typer.Option("--style-strength", help="How much the style steers the dance: 0 = ignore it, 1 = default, > 1 = more of it (recorded in the .json).")] = 1.0,
    structure: Annotated[str, typer.Option("--structure", help="on: repeated sections of the song (a chorus) get the same moves, or their mirror image, as a choreographer would; off: every section is danced anew. The motion-graph model only.", show_default=True)] = "on",
    seed: Annotated[Optional[int], typer.Option("--seed", "-s", min=0, help="Random seed. Each song's own seed is derived from it and the song's file name (song_seed in the .json): one --seed gives each song of a batch its own dance, and the same song name, style and seed give the same dance again, here and in the Python API (choreo.generate(song, style, seed=S)). Default: a fresh one each run.")] = None,
    init_pose: Annotated[Optional[str], typer.Option("--init-pose", help="How the dance starts: 'random' (the default), a pose the model draws itself (the motion graph: a move of the style; GenDance models: a pose-VAE sample); or a dance/pose file whose first frame starts the dance.")] = None,
    render: Annotated[bool, typer.Option("--render", "-r", help="Also render each dance to a stick-figure MP4 whose soundtrack is the song (for a .music.npz: the song it was extracted from, when it is still there).")] = False,
    sheet: Annotated[bool, typer.Option("--sheet", help="Also write a contact sheet of 12 frames beside each dance, <song>.<style>.png, for a quick look (a flag here, as --render; `choreo render --sheet FILE.png` names its one file).")] = False,
    fast: Annotated[bool, typer.Option("--fast", help="With --render: a quick preview video (x264 ultrafast, as `render --fast`): faster, about 3-4x the file size.")] = False,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="Output folder (default: here), or a .npy file name for one song.")] = None,
    skip_existing: Annotated[bool, typer.Option("--skip-existing", help="Skip a song whose outputs are all there already (to resume a batch), instead of refusing; two runs at once share the batch (each dance is made by one of them).")] = False,
    model: ModelOpt = "default",
    force: Force = False,
    quiet: Quiet = False,
    export: Annotated[Optional[str], typer.Option("--export", help="Also export each dance (as `choreo export --format`): openpose-json, pose-images, pose-video, csv or json; into <dance>-<format>/ beside it.")] = None,
) -> None:
    """Write a new dance for each SONG, in a style: [bold]<song>.<style>.npy[/] (T, 21, 2) + a .json of how it was made.

    The dance lasts the whole song. Every run samples a new dance from the style (its Gaussian over
    prototype moves); [bold]--seed[/] makes it repeatable (the same song file name, style and seed: the same dance,
    as the Python API's generate(..., seed=S) makes it). With [bold]--render[/] the MP4's soundtrack is the song.

    Examples:

      choreo generate song.mp3 --style locking --render

      choreo generate *.wav --style popping --seed 7 -o dances/

      choreo generate song.wav --style popping --style waltz --sheet

      choreo generate song.wav --mix "popping=0.7,locking=0.3" --spread 0.5

      choreo generate song.wav --style krump --style-strength 2
    """
    from .. import api

    if structure not in ("on", "off"):
        raise ChoreoError(f"--structure must be on or off, got {structure!r}")
    if not style and mix is None:
        raise ChoreoError("give --style NAME|FILE (repeatable) or --mix \"a=0.7,b=0.3\" (see `choreo styles`)")
    if export is not None:
        from .export import check_export_options

        check_export_options(export, "512x768", 0.05, "body25", None, option="--export")
    if skip_existing and force:
        raise ChoreoError("--skip-existing and --force contradict each other: give one")
    if fast and not render:
        raise ChoreoError("--fast is for the video: give it with --render")
    if not (0 <= spread < math.inf):
        raise ChoreoError(f"--spread must be a finite number >= 0, got {spread}")
    if not (0 <= style_strength < math.inf):
        raise ChoreoError(f"--style-strength must be a finite number >= 0, got {style_strength}")
    # Everything that can be checked without the model is checked here, before torch is even imported:
    # a style typo, a bad -o, a missing song or a batch with nothing left to do costs a fraction of a second.
    specs = _checked_styles(api, style, mix, model, quiet)
    if init_pose is not None and init_pose != "random":
        api.read_init_pose(init_pose)  # a bad --init-pose fails once, before any song is read
    if out is not None and out.suffix == ".npy" and len(specs) > 1:
        raise OutputError(f"-o {out}: one file name for {len(specs)} styles; give a folder instead")
    failures: list[tuple[str, str]] = []
    present = []
    for song in songs:
        problem = (_missing(song) if not song.exists() else f"{song}: empty file (0 bytes)" if _is_empty(song)
                   else f"{song}: a text file, not audio" if _is_text(song) else None)
        if problem is None:
            present.append(song)
        else:
            failures.extend((_dance_name(song, label, len(specs)), problem) for _, label in specs)
    plan, skipped = _plan(present, specs, out, len(songs), render, sheet, skip_existing, force, export)
    todo = [song for song, jobs in plan if any(job[1] not in skipped for job in jobs)]
    total = len(failures) + sum(len(jobs) for _, jobs in plan)
    if not todo:  # nothing to dance: no model, no music
        _say_skipped(plan, skipped, quiet)
        report_batch(failures, total, "dance" if len(specs) > 1 else "song")
        return
    from ..audio.reader import MusicReader

    # The first song still to do is read ahead, in a second process, while the model loads here.
    first = next((s for s in todo if api.is_audio_song(s)), None)
    note = first_run_note(quiet) if first is not None else False
    with MusicReader(api.load_music, api.add_harmony, enabled=None if first is not None else False) as reader:
        # While the model loads here, a second process reads the first song's rhythm channels (all that the
        # default model dances to; the harmony follows there if the model turns out to want it).
        if first is not None:
            reader.ahead(first, harmony=None)  # the rhythm now; the harmony later, if the model reads it
            if note and reader.running:  # compiled here while the helper compiles librosa's kernels
                from ..audio.beats import precompile

                precompile()
        _generate(api, reader, plan, skipped, specs, failures, total, seed, spread, style_strength, init_pose, fast,
                  model, force, quiet, export, structure == "on", skip_existing)


# The words a flag's value would be: `--render true` makes "true" a song, which then is not there.
_FLAG_WORDS = frozenset({"true", "false", "yes", "no", "on", "off", "0", "1"})


def _missing(song: Path) -> str:
    if song.name.lower() in _FLAG_WORDS:
        return f"{song}: no such file (a flag such as --render takes no value: write --render, not --render {song})"
    return f"{song}: no such file"


def _is_empty(song: Path) -> bool:
    try:
        return song.is_file() and song.stat().st_size == 0
    except OSError:
        return False  # the reader says what is wrong with it


def _is_text(song: Path) -> bool:
    """Whether a file is plain text (a note saved as .mp3, a playlist): its first 4 KB decode as UTF-8 and
    hold no control character but tabs and line ends. Audio and feature files never do (binary headers),
    so this refuses no song; the model is then not loaded for nothing."""
    try:
        with open(song, "rb") as f:
            head = f.read(4096)
    except OSError:
        return False  # the reader says what is wrong with it
    if not head:
        return False
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:  # not just a character cut at the 4 KB boundary
            return False
        text = head[: exc.start].decode("utf-8")
    return all(c.isprintable() or c in "\t\n\r" for c in text)


def _dance_name(song, label: str, n_styles: int) -> str:
    return str(song) if n_styles == 1 else f"{song} ({label})"


def _checked_styles(api, style, mix, model, quiet) -> list:
    """``[(spec, label)]`` for the --style/--mix given, every name found and every file read, without loading
    the model: the names are looked up in your style folder and the model's (registry.json says where)."""
    from ..styles import Style, parse_mix, resolve_style

    dirs = api.style_dirs(model)  # an unknown --model fails here too
    specs = []
    for text in _style_specs(style, mix):
        spec = parse_mix(text) if api.is_mix(text) else text
        for name in [n for n, _ in spec] if isinstance(spec, list) else [spec]:
            Style.load(resolve_style(name, dirs))  # "unknown style 'lockng' (did you mean 'locking'? ...)"
        spec = api.canonical_style(spec, model)  # "Hip-Hop" -> "hiphop": file names say the style's name
        if isinstance(spec, list):
            note = _mix_note(spec)
            if note and not quiet:
                console.print(f"[yellow]note:[/] {escape(note)}", soft_wrap=True)
        specs.append((spec, api.style_label(spec)))
    return specs


def _plan(songs, specs, out, n_songs, render, sheet, skip_existing, force, export):
    """Per song, its dances ``[(spec, npy, mp4, png)]``, and the .npy of those already there (with
    --skip-existing); every output is checked writable first rather than after minutes of work."""
    from ..io_utils import check_writable

    plan = []
    for song in songs:
        jobs = []
        for spec, label in specs:
            npy, mp4 = _outputs(song, label, out, n_songs, render)
            jobs.append((spec, npy, mp4, npy.with_suffix(".png") if sheet else None))
        plan.append((song, jobs))
    claimed: dict[Path, Path] = {}
    skipped: set[Path] = set()
    for song, jobs in plan:
        for spec, npy, mp4, png in jobs:
            if npy.resolve() in claimed:
                other = claimed[npy.resolve()]
                what = "is given twice" if other.resolve() == song.resolve() else f"and {other} both would write {npy}"
                raise OutputError(f"{song} {what}; give each song once, or use separate -o folders")
            claimed[npy.resolve()] = song
            paths = _set_paths(npy, mp4, png)
            if skip_existing and all(p.exists() for p in paths):
                skipped.add(npy)
                continue
            for path in paths:  # with --skip-existing, a song's incomplete outputs are made again
                check_writable(path, force or skip_existing)
            if export is not None:
                from ..export import export_folder
                from ..outputs import check_target

                check_target(export_folder(npy.parent, npy.stem, export), force or skip_existing, folder=True)
    return plan, skipped


def _set_paths(npy, mp4, png) -> list:
    """The files of one dance that --skip-existing looks for."""
    return [p for p in (npy, npy.with_suffix(".json"), mp4, png) if p is not None]


def _claimed(stack, todo, quiet) -> list:
    """With --skip-existing, the dances of ``todo`` this run makes: each is claimed (held in ``stack``) before
    its song is read, so that two runs resuming one batch share it; one claimed by another live run, or
    completed by one meanwhile, is left to that run."""
    from ..outputs import claim

    mine = []
    for job in todo:
        _, npy, mp4, png = job
        if not stack.enter_context(claim(npy)):
            why = "being made by another run"
        elif all(p.exists() for p in _set_paths(npy, mp4, png)):
            why = "made meanwhile by another run"
        else:
            mine.append(job)
            continue
        if not quiet:
            console.print(f"[dim]skipped[/] {escape(str(npy))} ({why})", soft_wrap=True)
    return mine


def _no_beats(song, model) -> str:
    """What a dance does on a song without beats (silence, or no steady pulse: tempo_bpm 0 in its .json)."""
    grid = getattr(getattr(model, "config", None), "default_bpm", None)
    what = (f"the dance steps on a steady {grid:g} BPM grid instead" if isinstance(grid, (int, float)) and grid > 0
            else "the dance follows the music's loudness and onsets only")
    return f"{song.name}: no beats found (silence, or no steady pulse; tempo_bpm 0 in the .json): {what}"


def _say_skipped(jobs_or_plan, skipped, quiet) -> None:
    for _, npy, _, _ in (job for _, jobs in jobs_or_plan for job in jobs):
        if npy in skipped and not quiet:
            console.print(f"[dim]skipped[/] {escape(str(npy))} (already there)", soft_wrap=True)


def _generate(api, reader, plan, skipped, specs, failures, total, seed, spread, style_strength, init_pose, fast,
              model, force, quiet, export, structure: bool = True, resume: bool = False) -> None:
    import secrets

    from ..audio import numba_cache

    from ..generators.base import uses_harmony

    loaded = api.load_model(model)
    for spec, _ in specs:
        api.load_style(spec, loaded)  # a style fitted for another model fails once, before any song is read
    if seed is None:  # one drawn seed for the batch, printed, so the whole batch can be made again
        seed = secrets.randbits(31)
    # Songs whose music the second process reads, one ahead of the song being danced and rendered.
    to_read = [song for song, jobs in plan if api.is_audio_song(song) and any(job[1] not in skipped for job in jobs)]
    following = dict(zip(to_read, to_read[1:]))
    harmony = uses_harmony(loaded)  # the chroma and pitch channels, only for a model that reads them
    with progress(quiet) as bar:
        task = bar.add_task("generating", total=total)
        bar.advance(task, len(failures))
        for n, (song, jobs) in enumerate(plan, 1):
            todo = [job for job in jobs if job[1] not in skipped]
            _say_skipped([(song, jobs)], skipped, quiet)
            bar.advance(task, len(jobs) - len(todo))
            if not todo:
                continue
            where = f"[{n}/{len(plan)}] {song.name}" if len(plan) > 1 else song.name
            with contextlib.ExitStack() as stack:
                if resume:  # another run resuming this batch may be at this song: each dance is made once
                    mine = _claimed(stack, todo, quiet)
                    bar.advance(task, len(todo) - len(mine))
                    todo = mine
                    if not todo:
                        continue
                soundtrack = None
                if any(mp4 is not None for _, _, mp4, _ in todo) and api.is_audio_song(song):
                    # The song's AAC is encoded by ffmpeg beside its music and dance, then copied into each
                    # video (the same track for all its styles).
                    from ..video import Soundtrack

                    try:
                        soundtrack = stack.enter_context(Soundtrack(song))
                    except ChoreoError:
                        pass  # not a song: reading its music says so, below
                try:
                    stage = bar.add_task(f"  {where}: music", total=None, transient=True)
                    try:
                        music = reader.read(song, progress=lambda d, t: bar.update(stage, completed=d, total=t), harmony=harmony)
                        if api.is_audio_song(song):
                            numba_cache.mark_warm()
                    finally:
                        bar.remove_task(stage)
                except Exception as exc:  # noqa: BLE001 - the song's failure, once per dance it was to give
                    lost: list = []
                    with each_input(lost, song):
                        raise exc
                    failures.extend((_dance_name(song, api.style_label(spec), len(specs)), lost[0][1]) for spec, *_ in todo)
                    bar.advance(task, len(todo))
                    continue
                finally:  # the next song is read there while this one is danced and rendered
                    if song in following:
                        reader.ahead(following[song], harmony=harmony)
                if not quiet and len(getattr(music, "beat_times", ())) < 2:
                    console.print(f"[yellow]warning:[/] {escape(_no_beats(song, loaded))}", soft_wrap=True)
                for spec, npy, mp4, png in todo:
                    with each_input(failures, _dance_name(song, api.style_label(spec), len(specs))):
                        _one_dance(api, bar, task, where, song, music, spec, npy, mp4, png, loaded, seed, spread, init_pose,
                                   style_strength, force, quiet, export, fast, soundtrack, structure, resume)
                    bar.advance(task)
    report_batch(failures, total, "dance" if len(specs) > 1 else "song")


def _one_dance(api, bar, task, where, song, music, spec, npy, mp4, png, loaded, seed, spread, init_pose, style_strength, force, quiet, export=None,
               fast: bool = False, soundtrack=None, structure: bool = True, resume: bool = False) -> None:
    label = api.style_label(spec)
    bar.update(task, description=f"{where}: {label}: dance")
    dance = api.generate(song, spec, model=loaded, seed=seed, spread=spread, init_pose=init_pose, music=music,
                         style_strength=style_strength, structure=structure)
    seconds = dance.metadata.get("style_seconds")
    if seconds is not None and seconds < api.SHORT_STYLE_SECONDS and not quiet:
        console.print(f"[yellow]warning:[/] style {escape(label)} has only {seconds:.0f} s of distinct moves: a long song "
                      f"repeats them (fit it from more coach clips, {api.SHORT_STYLE_SECONDS:.0f} s or more)", soft_wrap=True)
    from ..outputs import OutputSet

    # The dance's outputs are one set: all are written in a staging folder beside them, then appear
    # together (exclusively: a run racing this one on the same names fails instead of replacing it);
    # a failure or a signal on the way leaves the old set, if any, whole.
    with OutputSet(force=force, resume=resume) as outputs:
        staged_npy = outputs.file(npy)
        outputs.file(npy.with_suffix(".json"))
        dance.save(staged_npy)
        written = [npy, npy.with_suffix(".json")]
        still = dance.metadata.get("frozen_share", 0.0)
        if still > api.FROZEN_WARNING and not quiet:
            console.print(f"[yellow]warning:[/] {escape(npy.name)} stands still for {still:.0%} of the song "
                          "(try another --seed, a higher --spread, or another model)")
        if mp4 is not None:
            if soundtrack is not None:  # its sound and its music from one version of the song, or an error
                soundtrack.expect(getattr(music, "source_version", None))
            soundtrack = soundtrack or song
            if song.name.endswith(api.MUSIC_SUFFIX):
                soundtrack, why = music.source_song() if hasattr(music, "source_song") else (None, "")
                if soundtrack is None and not quiet:
                    console.print(f"[yellow]warning:[/] {escape(mp4.name)} has no sound: {escape(song.name)} is music features, "
                                  f"and {escape(why)}", soft_wrap=True)
            bar.update(task, description=f"{where}: {label}: video")
            frames = bar.add_task("  frames", total=len(dance.poses), transient=True)
            try:
                api.render(dance.poses, outputs.file(mp4), music=soundtrack,
                           progress=lambda d, t: bar.update(frames, completed=d, total=t), preset="ultrafast" if fast else "stick")
            finally:
                bar.remove_task(frames)
            written.append(mp4)
        if png is not None:
            from ..video import render_sheet

            render_sheet(dance.poses, outputs.file(png), fps=dance.fps)
            written.append(png)
        if export is not None:
            import dataclasses

            from ..export import export_dance, export_folder, load_dance
            from .export import export_owned

            folder = export_folder(npy.parent, npy.stem, export)
            staged = outputs.folder(folder, owned=export_owned(npy.stem))
            source = dataclasses.replace(load_dance(staged_npy), path=npy.absolute())  # it records the final name
            export_dance(source, export, staged.parent)
            written.append(folder)
        if outputs.commit() is None:
            if not quiet:
                console.print(f"[dim]skipped[/] {escape(str(npy))} (made meanwhile by another run)", soft_wrap=True)
            return
    if quiet:
        print_paths(written)
    else:
        names = ", ".join(str(p) for p in written[:-1]) + f" and {written[-1]}"
        console.print(f"[green]wrote[/] {escape(names)}  ({dance.seconds:.1f} s, seed {dance.metadata['seed']}, "
                      f"song seed {dance.metadata['song_seed']})", soft_wrap=True)
