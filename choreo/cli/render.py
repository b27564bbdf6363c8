"""``choreo render``: any dance or coach clip -> a stick-figure MP4 with the music, and contact sheets."""

from __future__ import annotations

import math
import re
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..errors import OutputError
from ._common import Force, Quiet, command, console, print_paths, progress


class Layout(str, Enum):
    choreo21 = "choreo21"
    body25 = "body25"
    coco17 = "coco17"
    coco18 = "coco18"
    mpi15 = "mpi15"


class Camera(str, Enum):
    auto = "auto"
    follow = "follow"
    fixed = "fixed"


def _parse_size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX*]\s*(\d+)\s*", text)
    if not m:
        raise OutputError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 640x480")
    return int(m.group(1)), int(m.group(2))


def _sidecar_song(dance: Path) -> tuple[Optional[Path], Optional[str]]:
    """The ``song`` of ``<stem>.json`` beside a generated ``.npy`` -> (path if it is audio, a note)."""
    from ..api import is_audio_song, sidecar_song

    song = sidecar_song(dance) if dance.suffix.lower() == ".npy" else None
    if song is None:
        return None, None
    sidecar = dance.with_suffix(".json").name
    if is_audio_song(song):
        return song, f"music: {song} (the song named in {sidecar})"
    if song.is_file():
        return None, f"the song in {sidecar} is music features ({song.name}), not audio: rendering without music (give --music SONG)"
    return None, f"the song in {sidecar} ({song}) is not there: rendering without music"


def _refuse_dance_metadata(path: Path) -> None:
    """``render song.locking.json``, the .json that `generate` writes beside a dance: say to render the .npy."""
    if path.suffix.lower() != ".json" or not path.is_file():
        return
    import json

    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return  # not JSON: the reader says what it is
    if isinstance(data, dict) and "choreo_version" in data and "model" in data:
        dance = path.with_suffix(".npy")
        where = f": choreo render {dance}" if dance.is_file() else f" ({dance.name}, which is not there)"
        raise OutputError(f"{path}: is how a dance was made (its metadata), not the dance; render the dance{where}")


@command("render")
def render(
    dance: Annotated[
        Path,
        typer.Argument(
            help="The dance: a .npy of `choreo generate`, a coach clip (.npz, .bvh, .npy, OpenPose .json), "
            "an OpenPose output folder, or a dance video (its dancer's poses are extracted, and cached).",
            show_default=False,
        ),
    ],
    music: Annotated[
        Optional[Path],
        typer.Option(
            "--music",
            help="Song to mux into the video. Default: for a generated .npy, the `song` in its <stem>.json "
            "sidecar; for a data-pack clip, its own song when the pack has it.",
        ),
    ] = None,
    no_music: Annotated[bool, typer.Option("--no-music", help="A silent video, even when a song is known.")] = False,
    music_offset: Annotated[
        Optional[float],
        typer.Option("--music-offset", help="Time in the song (s) at which the dance starts; negative delays the song."),
    ] = None,
    output: Annotated[
        Optional[Path], typer.Option("--output", "-o", help="The MP4 to write. Default: <dance name>.mp4 in the current folder.")
    ] = None,
    sheet: Annotated[
        Optional[Path], typer.Option("--sheet", help="Also write a contact sheet of 12 frames to this PNG (`generate --sheet` is a flag: the PNG goes beside each dance).")
    ] = None,
    no_video: Annotated[bool, typer.Option("--no-video", help="Write only the --sheet, no MP4.")] = False,
    size: Annotated[str, typer.Option("--size", help="Video size WIDTHxHEIGHT (even numbers).")] = "640x480",
    fps: Annotated[float, typer.Option("--fps", help="Frame rate of the video (the dance is resampled to it).")] = 30.0,
    source_fps: Annotated[
        Optional[float],
        typer.Option("--source-fps", help="Frame rate of an OpenPose folder or .npy clip (default 30)."),
    ] = None,
    layout: Annotated[
        Optional[Layout],
        typer.Option("--layout", help="Joint order of a .npy: choreo21 (default for 21 joints), body25, coco17, coco18, mpi15."),
    ] = None,
    left_color: Annotated[str, typer.Option("--left-color", help="Left limbs: #rrggbb, r,g,b or a name.")] = "#ff8c1e",
    right_color: Annotated[str, typer.Option("--right-color", help="Right limbs.")] = "#2896ff",
    center_color: Annotated[str, typer.Option("--center-color", help="Spine, neck and head.")] = "#ebebeb",
    background: Annotated[str, typer.Option("--background", help="Background colour.")] = "#101018",
    line_width: Annotated[Optional[int], typer.Option("--line-width", min=1, help="Line width in pixels (default: height / 160).")] = None,
    camera: Annotated[
        Camera,
        typer.Option("--camera", help="auto: still, panning lazily when a travelling dancer nears the edge; follow: "
                     "the hips stay centred; fixed: the whole clip fits in the frame."),
    ] = Camera.auto,
    follow: Annotated[bool, typer.Option("--follow", hidden=True, help="The same as --camera follow.")] = False,
    over: Annotated[
        Optional[Path],
        typer.Option("--over", help="Draw the clip over this video, its source, to check an extraction (writes <clip>.over.mp4, with the video's sound)."),
    ] = None,
    fast: Annotated[
        bool,
        typer.Option("--fast", help="A quick preview: the x264 'ultrafast' preset, faster and about 4x the file size."),
    ] = False,
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Render a dance as a stick-figure MP4 (left limbs orange, right blue), with the song muxed in sync.

    Writes [bold]<dance>.mp4[/] in the current folder (or -o FILE.mp4); --sheet adds a PNG of 12 frames.

    Examples:

      choreo render song.locking.npy          (the song named in song.locking.json is muxed in)

      choreo render clip.npz --music song.mp3 -o clip.mp4 --sheet clip.png

      choreo render openpose_out/ --source-fps 25

      choreo render song.locking.npy --fast   (a preview: faster, a bigger file)

      choreo render class.motion.npz --over class.mp4   (the extracted skeleton over its video)
    """
    from .. import skeleton
    from ..io_utils import check_writable
    from ..motion_io import _clip_name, read_motion
    from ..video import check_size, parse_color, probe_audio, render_sheet, render_video

    width, height = check_size(_parse_size(size))
    colors = {"left": parse_color(left_color), "right": parse_color(right_color), "center": parse_color(center_color)}
    bg = parse_color(background)
    if no_video and sheet is None:
        raise OutputError("--no-video needs --sheet (otherwise there is nothing to write)")
    if not (1 <= fps <= 240):
        raise OutputError(f"--fps must be between 1 and 240, got {fps}")
    if source_fps is not None and not (0 < source_fps < math.inf):
        raise OutputError(f"--source-fps must be a number > 0, got {source_fps}")
    if music_offset is not None and not math.isfinite(music_offset):
        raise OutputError(f"--music-offset must be a finite number of seconds, got {music_offset}")
    _refuse_dance_metadata(dance)
    name = _clip_name(dance)
    if over is not None:
        return _render_over(dance, over, output, name, layout, source_fps, fast, force, quiet)
    video = None if no_video else (output or Path.cwd() / f"{name}.mp4")
    if video is not None:
        if video.suffix.lower() != ".mp4":
            raise OutputError(f"{video}: the video must be an .mp4 file")
        check_writable(video, force)
    if sheet is not None:
        if sheet.suffix.lower() != ".png":
            raise OutputError(f"{sheet}: the contact sheet must be a .png file")
        check_writable(sheet, force)
    if music is not None and no_music:
        raise OutputError("--music and --no-music contradict each other")
    if music is not None:
        probe_audio(music)

    motion = read_motion(dance, layout=layout.value if layout else None, fps=source_fps)
    poses = motion.poses
    if abs(fps - motion.fps) > 1e-6:
        poses = skeleton.resample(poses, motion.fps, fps)

    offset = music_offset if music_offset is not None else 0.0
    if video is not None and music is None and not no_music:
        song, note = _sidecar_song(dance)
        if song is None and motion.music is not None:
            song, note = motion.music, f"music: {motion.music} (the clip's own song, from the data pack's manifest)"
            if music_offset is None:
                offset = motion.music_offset_s
        if note and not quiet:
            console.print(note, soft_wrap=True)
        music = song

    from ..outputs import OutputSet

    style = dict(colors=colors, background=bg, line_width=line_width, follow="follow" if follow else camera.value)
    with OutputSet(force=force) as outputs:  # the video and the sheet appear together, exclusively, or not at all
        if video is not None:
            with progress(quiet, transient=True) as bar:
                task = bar.add_task(f"rendering {name}", total=len(poses))
                render_video(
                    poses,
                    outputs.file(video),
                    music=music,
                    fps=fps,
                    size=(width, height),
                    progress=lambda done, total: bar.update(task, completed=done),
                    music_offset=offset,
                    preset="ultrafast" if fast else "stick",
                    **style,
                )
        if sheet is not None:
            render_sheet(poses, outputs.file(sheet), fps=fps, **style)
        outputs.commit()
    print_paths([p for p in (video, sheet) if p is not None])


def _render_over(dance: Path, over: Path, output: Optional[Path], name: str, layout, source_fps, fast: bool,
                 force: bool, quiet: bool) -> None:
    """``render CLIP --over VIDEO``: the clip's skeleton drawn on its source video."""
    from ..io_utils import check_writable
    from ..motion_io import read_motion
    from ..pose.overlay import render_overlay

    target = output or Path.cwd() / f"{name}.over.mp4"
    if target.suffix.lower() != ".mp4":
        raise OutputError(f"{target}: the video must be an .mp4 file")
    if target.resolve() == over.resolve():
        raise OutputError(f"{target}: is the source video; choose another -o")
    check_writable(target, force)
    motion = read_motion(dance, layout=layout.value if layout else None, fps=source_fps)
    from ..outputs import OutputSet

    with progress(quiet, transient=True) as bar, OutputSet(force=force) as outputs:
        task = bar.add_task(f"drawing {name} over {over.name}", total=None)
        render_overlay(over, [(motion.poses, motion.music_offset_s)], outputs.file(target), image_size=motion.image_size,
                       progress=lambda done, total: bar.update(task, completed=done, total=total),
                       preset="ultrafast" if fast else "veryfast", name=str(dance), source_sha256=_source_sha256(dance))
        outputs.commit()
    if not quiet:
        note = _overlay_span_note(over, motion)
        if note:
            console.print(f"[dim]note:[/] {note}", soft_wrap=True)
    print_paths([target])


def _overlay_span_note(video: Path, motion) -> Optional[str]:
    """The overlay runs from the clip's first frame to its last: say so when that leaves out more than a
    second of the video (a fade-out with nobody in it, or a clip extracted with --start/--end)."""
    from ..pose.video import probe

    try:
        seconds = probe(video).seconds
    except Exception:  # noqa: BLE001 - a note only; the overlay itself was written
        return None
    start = max(0.0, float(motion.music_offset_s or 0.0))
    end = min(seconds, start + len(motion.poses) / 30.0)
    left_out = [f"its first {start:.1f} s" if start > 1.0 else "", f"its last {seconds - end:.1f} s" if seconds - end > 1.0 else ""]
    left_out = [part for part in left_out if part]
    if not seconds or not left_out:
        return None
    return (f"the overlay covers {start:.1f}-{end:.1f} s of {video.name} ({seconds:.1f} s), where the clip is: "
            f"{' and '.join(left_out)} are left out")


def _source_sha256(clip: Path) -> Optional[str]:
    """The ``source_sha256`` a clip extracted from a video records (None for anything else)."""
    if clip.suffix.lower() != ".npz" or not clip.is_file():
        return None
    import numpy as np

    try:
        with np.load(clip, allow_pickle=False) as z:
            return str(z["source_sha256"]) if "source_sha256" in z.files else None
    except Exception:  # noqa: BLE001 - not a readable .npz: read_motion says why
        return None
