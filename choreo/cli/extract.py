"""``choreo extract``: music features of songs (and model-space poses of coach clips), one file per input."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Annotated, List, Optional

import typer

from ..errors import ChoreoError
from ..messages import describe_failure
from ._common import Force, OutDir, Quiet, command, console, fail, first_run_note, print_paths, progress, report_batch

# Inputs that are dance clips, not songs: handed to choreo.motion_io.
MOTION_SUFFIXES = frozenset({".npz", ".bvh", ".json", ".npy"})
MUSIC_SUFFIX = ".music.npz"


def music_output_path(song: Path, out_dir: Path) -> Path:
    """``<out_dir>/<song stem>.music.npz``."""
    return out_dir / f"{song.stem}{MUSIC_SUFFIX}"


def _is_motion_input(path: Path) -> bool:
    return path.is_dir() or path.suffix.lower() in MOTION_SUFFIXES


def _is_video_input(path: Path) -> bool:
    """A dance video (or a still image, refused by the video reader with its reason); an .mp4 or .webm
    that holds only sound is a song."""
    from ..pose.video import IMAGE_SUFFIXES, is_dance_video

    return (path.is_file() and path.suffix.lower() in IMAGE_SUFFIXES) or is_dance_video(path)


def _split_message(message: str, name: str) -> tuple[str, str]:
    """``"<file>: <reason>"`` -> (file, reason) for the batch summary; (name, message) when no file leads it."""
    subject, sep, reason = message.partition(": ")
    if sep and (subject == name or (" " not in subject and ("/" in subject or "." in subject))):
        return subject, reason
    return name, message


@command("extract")
def extract_command(
    inputs: Annotated[
        List[Path],
        typer.Argument(
            help="Songs (wav, flac, ogg, mp3, m4a, aac, ... any rate, any channels), dance videos "
            "(mp4, mov, webm, mkv, avi), or coach clips (.npz, .bvh, .npy, OpenPose .json or folders).",
            show_default=False,
        ),
    ],
    out_dir: OutDir = None,
    layout: Annotated[
        Optional[str],
        typer.Option(
            "--layout", help="Joint layout of plain .npy coach clips (choreo21, body25, coco17, coco18, mpi15)."
        ),
    ] = None,
    fps: Annotated[
        Optional[float], typer.Option("--source-fps", "--fps", help="Frame rate of coach clips that do not store one (OpenPose, .npy); the same option as in render and fit-style (--fps is its old name here).")
    ] = None,
    trim_start: Annotated[Optional[float], typer.Option("--trim-start", min=0.0, help="Seconds to cut from the start of every coach clip (default: a BVH's calibration T-pose is found and cut; 0 keeps it).")] = None,
    trim_end: Annotated[Optional[float], typer.Option("--trim-end", min=0.0, help="Seconds to cut from the end of every coach clip (default: as --trim-start).")] = None,
    person: Annotated[Optional[str], typer.Option("--person", help="Which dancer of a video: N (1 = the leftmost), or 'all' for one clip each. Default: the largest and most central.")] = None,
    start: Annotated[Optional[float], typer.Option("--start", min=0.0, help="Seconds into each video where the clip begins.")] = None,
    end: Annotated[Optional[float], typer.Option("--end", min=0.0, help="Seconds into each video where the clip ends.")] = None,
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Extract features: 36 music channels at 30 fps per song, dancers' poses from videos, model-space poses per coach clip.

    Each song becomes [bold]<DIR>/<song>.music.npz[/]: the (T, 36) matrix (20 MFCC, 12 constant-Q chroma, pitch, RMS, beat, onset strength; frame t = audio time t/30 s), the channel names, the beat times in seconds, the tempo and the duration. Each video becomes [bold]<DIR>/<video>.motion.npz[/]: the dancer's 21 joints in the video's pixels at 30 fps (found by MediaPipe BlazePose, offline), and its soundtrack [bold]<video>.soundtrack.m4a[/] beside it, so the clip is music-paired for `choreo train`. Each coach clip becomes [bold]<DIR>/<clip>.motion.npz[/].

    A bad file does not stop the others: they are listed at the end and the exit code is 1. Existing outputs are kept unless --force.

    Examples:

      choreo extract song.mp3                          (writes ./song.music.npz)

      choreo extract music/*.ogg coach/ -o features/ --force

      choreo extract class.mp4 --person all --start 5 --end 65   (one clip per dancer)

    Check a video's extraction with: choreo render class.motion.npz --over class.mp4
    """  # noqa: E501
    if fps is not None and not (0 < fps < math.inf):
        raise ChoreoError(f"--source-fps must be a number > 0, got {fps}")
    if layout is not None:
        from ..skeleton import LAYOUTS

        if layout not in LAYOUTS:
            raise ChoreoError(f"--layout {layout!r}: unknown layout (choose {', '.join(LAYOUTS)})")
    out_dir = Path(out_dir) if out_dir is not None else Path(".")
    failures: list[tuple[str, str]] = []
    total = 0  # files tried (a folder of coach clips counts each clip)
    written_by: dict[Path, Path] = {}  # output -> the input that claimed it in this run

    from .. import api
    from ..audio.reader import MusicReader

    songs = [Path(s) for s in inputs if _is_song_input(Path(s))]
    if songs:
        first_run_note(quiet)
    following = dict(zip(songs, songs[1:]))
    # Two songs or more: every other one is read in a second process while this one reads the next.
    # The reader first: it forks only a process without other threads, and the progress bar starts one.
    with MusicReader(api.load_music, api.add_harmony, enabled=None if len(songs) > 1 else False) as reader, progress(quiet) as bar:
        files_task = bar.add_task("extracting", total=len(inputs))
        for source in inputs:
            source = Path(source)
            bar.update(files_task, description=source.name)
            try:
                if not source.exists():
                    raise ChoreoError(f"{source}: no such file or folder")
                if _is_video_input(source):
                    clips = _extract_video(source, out_dir, force, person, start, end, bar, quiet, written_by)
                    total += clips
                elif _is_motion_input(source):
                    clip_failures, clips = _extract_motion(source, out_dir, force, layout, fps, bar, quiet, trim_start, trim_end,
                                                           person, start, end)
                    total += clips
                    failures.extend(clip_failures)
                else:
                    _extract_song(source, out_dir, force, written_by, bar, quiet, reader, following.get(source))
                    total += 1
            except Exception as exc:  # noqa: BLE001 - the batch runner's rule: any failure is this input's line
                if isinstance(exc, (KeyboardInterrupt,)) or (os.environ.get("CHOREO_DEBUG") and not isinstance(exc, ChoreoError)):
                    raise
                total += 1
                failures.append(_split_message(describe_failure(exc, source), str(source)))
            bar.advance(files_task)
    if not quiet and total > len(failures):
        console.print(f"[green]done:[/] {total - len(failures)} of {total} written to {out_dir}")
    if total == 1 and len(failures) == 1:  # a single input: just its one-line error
        raise fail(": ".join(failures[0]))
    report_batch(failures, total)


def _is_song_input(path: Path) -> bool:
    """What the extract loop treats as a song: a file that is neither a dance video nor a coach clip."""
    return path.is_file() and not _is_motion_input(path) and not _is_video_input(path)


def _extract_song(song: Path, out_dir: Path, force: bool, written_by: dict[Path, Path], bar, quiet: bool, reader,
                  next_song: Optional[Path]) -> None:
    from ..errors import OutputError
    from ..io_utils import check_writable

    target = music_output_path(song, out_dir)
    if target in written_by:
        raise OutputError(
            f"{song}: same name as {written_by[target]} (both would write {target}); use separate -o folders"
        )
    written_by[target] = song
    try:
        check_writable(target, force)  # refuse before the work, not after
    except OutputError as exc:
        raise OutputError(f"{song}: {exc}") from None
    if not reader.is_queued(song) and next_song is not None:
        reader.ahead(next_song)  # read there while this one is read here
    task = bar.add_task(f"  {song.name}", total=None, transient=True)
    try:
        music = reader.read(song, progress=lambda done, frames: bar.update(task, completed=done, total=frames))
    finally:
        bar.remove_task(task)
    music.save(target, force=force)
    from ..audio import numba_cache

    numba_cache.mark_warm()
    if quiet:
        print_paths([target])
    else:
        bar.console.print(
            f"[green]wrote[/] {target}  ({music.n_frames} frames, {music.duration:.1f} s, "
            f"{music.tempo:.1f} BPM, {len(music.beat_times)} beats)",
            soft_wrap=True,
        )


def _extract_video(video: Path, out_dir: Path, force: bool, person, start, end, bar, quiet: bool, written_by: dict) -> int:
    """One video -> its dancers' clips and soundtrack; returns the number of clips written."""
    import time

    from ..pose.clip import extract_video

    task = bar.add_task(f"  {video.name}", total=None, transient=True)
    stage_began: dict[str, float] = {}

    def report(stage: str, done: int, total: int) -> None:
        began = stage_began.setdefault(stage, time.perf_counter())
        rate = f" ({done / (time.perf_counter() - began):.0f} frames/s)" if done > 1 else ""
        bar.update(task, description=f"  {video.name}: {stage}{rate}", completed=done, total=total)

    try:
        result = extract_video(video, out_dir, person=person, start=start, end=end, force=force, progress=report,
                               claimed=written_by)
    finally:
        bar.remove_task(task)
    if quiet:
        print_paths(result.written + ([result.soundtrack] if result.soundtrack is not None else []))
    else:
        p = result.poses
        how = "from the cache" if p.from_cache else f"{p.frames_per_second:.0f} frames/s"
        for path, share in zip(result.written, p.found or [1.0] * len(result.written)):
            bar.console.print(f"[green]wrote[/] {path}  (pose found in {100 * share:.0f}% of the frames; {how})", soft_wrap=True)
        if result.soundtrack is not None:
            bar.console.print(f"[green]soundtrack[/] {result.soundtrack}", soft_wrap=True)
        if result.message:
            bar.console.print(result.message, soft_wrap=True)
    return len(result.written)


def _extract_motion(
    clip: Path, out_dir: Path, force: bool, layout, fps, bar, quiet: bool, trim_start=None, trim_end=None,
    person=None, start=None, end=None,
) -> tuple[list[tuple[str, str]], int]:
    """Hand a coach clip (or folder of clips) to choreo.motion_io; returns (failures, clips tried)."""
    try:
        from ..motion_io import extract_motion
    except ImportError:
        raise ChoreoError(f"{clip}: not an audio file (and motion clips cannot be read by this installation)") from None
    options = {key: value for key, value in (("layout", layout), ("fps", fps), ("trim_start", trim_start), ("trim_end", trim_end),
                                             ("person", person), ("start", start), ("end", end))
               if value is not None}
    result = extract_motion(clip, out_dir, force, **options)
    written, failures = result if isinstance(result, tuple) else (result, [])
    if quiet:
        print_paths(written)
    else:
        for path in written:
            bar.console.print(f"[green]wrote[/] {path}", soft_wrap=True)
    failures = [_split_message(reason, name) for name, reason in failures]
    return failures, len(written) + len(failures)
