"""``choreo generate``: a new dance for each song, in a style."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, List, Optional

import typer

from ..errors import ChoreoError, OutputError
from ._common import Force, ModelOpt, Quiet, Seed, command, console, progress, report_batch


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


@command("generate")
def generate_command(
    songs: Annotated[List[Path], typer.Argument(help="Song files (wav, mp3, flac, ogg, m4a, ...) or .music.npz from `choreo extract`.", show_default=False)],
    style: Annotated[Optional[str], typer.Option("--style", "-S", help="A style name (see `choreo styles`) or a style .json file.")] = None,
    mix: Annotated[Optional[str], typer.Option("--mix", help='Blend styles in attention-weight space, e.g. "popping=0.7,locking=0.3".')] = None,
    spread: Annotated[float, typer.Option("--spread", help="How far from the style's mean to sample: 0 = the mean, 1 = as varied as the coach clips.")] = 1.0,
    style_strength: Annotated[float, typer.Option("--style-strength", help="How much the style steers the dance: 0 = ignore it, 1 = default, > 1 = more of it (recorded in the .json).")] = 1.0,
    seed: Seed = None,
    init_pose: Annotated[Optional[str], typer.Option("--init-pose", help="'random' (a pose-VAE sample) or a dance/pose file whose first frame starts the dance.")] = None,
    render: Annotated[bool, typer.Option("--render", "-r", help="Also render each dance to a stick-figure MP4 with the song.")] = False,
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="Output folder (default: here), or a .npy file name for one song.")] = None,
    model: ModelOpt = "default",
    force: Force = False,
    quiet: Quiet = False,
    export: Annotated[Optional[str], typer.Option("--export", help="Also export each dance (as `choreo export --format`): openpose-json, pose-images, pose-video, csv or json; into <dance>-<format>/ beside it.")] = None,
) -> None:
    """Write a new dance for each SONG, in a style: [bold]<song>.<style>.npy[/] (T, 21, 2) + a .json of how it was made.

    The dance lasts the whole song. Every run samples a new dance from the style (its Gaussian over
    prototype moves); [bold]--seed[/] makes it repeatable.

    Examples:

      choreo generate song.mp3 --style locking --render

      choreo generate *.wav --style popping --seed 7 -o dances/

      choreo generate song.wav --mix "popping=0.7,locking=0.3" --spread 0.5

      choreo generate song.wav --style krump --style-strength 2
    """
    from .. import api

    if export is not None:
        from .export import check_export_options

        check_export_options(export, "512x768", 0.05, "body25", None, option="--export")
    if (style is None) == (mix is None):
        raise ChoreoError("give exactly one of --style NAME|FILE or --mix \"a=0.7,b=0.3\" (see `choreo styles`)")
    if not (0 <= spread < math.inf):
        raise ChoreoError(f"--spread must be a finite number >= 0, got {spread}")
    if not (0 <= style_strength < math.inf):
        raise ChoreoError(f"--style-strength must be a finite number >= 0, got {style_strength}")
    spec = style if style is not None else mix
    if mix is not None:
        from ..styles import parse_mix

        spec = parse_mix(mix)
    loaded = api.load_model(model)
    api.load_style(spec, loaded)  # a bad style fails once, before any song is read
    label = api.style_label(spec)
    if init_pose is not None and init_pose != "random":
        api.read_init_pose(init_pose)  # a bad --init-pose fails once, before any song is read
    plan = [(song, *_outputs(song, label, out, len(songs), render)) for song in songs]
    from ..io_utils import check_writable

    claimed: dict[Path, Path] = {}
    for song, npy, mp4 in plan:  # refuse up front rather than after minutes of work
        if npy.resolve() in claimed:
            other = claimed[npy.resolve()]
            what = "is given twice" if other.resolve() == song.resolve() else f"and {other} both would write {npy}"
            raise OutputError(f"{song} {what}; give each song once, or use separate -o folders")
        claimed[npy.resolve()] = song
        for path in (npy, npy.with_suffix(".json"), mp4):
            if path is not None:
                check_writable(path, force)
        if export is not None:
            from ..export import check_folder_writable, export_folder

            check_folder_writable(export_folder(npy.parent, npy.stem, export), force)
    failures: list[tuple[str, str]] = []
    with progress(quiet) as bar:
        task = bar.add_task("generating", total=len(plan))
        for song, npy, mp4 in plan:
            bar.update(task, description=f"{song.name}")
            try:
                dance = api.generate(song, spec, model=loaded, seed=seed, spread=spread, init_pose=init_pose, style_strength=style_strength)
                dance.save(npy, force=force)
                still = dance.metadata.get("frozen_share", 0.0)
                if still > api.FROZEN_WARNING and not quiet:
                    console.print(f"[yellow]warning:[/] {npy.name} stands still for {still:.0%} of the song "
                                  "(try another --seed, a higher --spread, or another model)")
                if mp4 is not None:
                    music = None if song.name.endswith(".music.npz") else song
                    api.render(dance.poses, mp4, music=music, force=force)
                if export is not None:
                    from ..export import export_dance

                    export_dance(npy, export, npy.parent, force=force)
                if not quiet:
                    console.print(f"[green]wrote[/] {npy}" + (f" and {mp4}" if mp4 else "") + f"  ({dance.seconds:.1f} s, seed {dance.metadata['seed']})")
            except ChoreoError as exc:
                failures.append((str(song), str(exc)))
            bar.advance(task)
    report_batch(failures, len(plan), "song")
