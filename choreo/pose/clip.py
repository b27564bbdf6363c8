"""Videos as coach clips: :func:`read_video_motion` (what ``read_motion`` does with a video) and
:func:`extract_video` (what ``choreo extract VIDEO`` writes).

``choreo extract dance.mp4`` writes ``dance.motion.npz``, a 2D clip like the data pack's: ``keypoints
(T, 21, 2)`` in the video's pixels (y down, 30 fps, gaps filled), ``confidence (T, 21)`` (0 where a joint
was filled in), ``joint_names``, ``fps``, ``image_size``, and where it came from: ``source_video``,
``source_sha256``, ``person``, ``start_s`` (the video time of frame 0). When the video has sound, its
soundtrack is written beside it (``dance.soundtrack.m4a``, the AAC stream copied; other codecs as ``.flac``) and
named in ``music_file`` with ``music_offset_s``, so the clip is a music-paired training clip.
With ``--person N`` the clip is ``dance.pN.motion.npz``; ``--person all`` writes one per dancer.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..errors import MotionError, OutputError
from ..io_utils import check_writable, save_npz
from .extract import PersonSpec, StageProgress, VideoPoses, _person_key, read_video

VIDEO_CLIP_FORMAT = "choreo-video-clip-1"


def _clip_name(video: Path, number: int, auto: bool) -> str:
    return video.stem if auto else f"{video.stem}.p{number}"


def read_video_motion(path, person: PersonSpec = None, start: Optional[float] = None, end: Optional[float] = None,
                      progress: StageProgress = None):
    """A video -> the :class:`~choreo.motion_io.Motion` of one dancer (default: the largest and most
    central), poses extracted once and cached by the video's content hash."""
    if person == "all":
        raise MotionError(f"{path}: --person all writes one clip per dancer: use `choreo extract --person all`")
    poses = read_video(path, person=person, start=start, end=end, progress=progress)
    return poses.motion(0, name=_clip_name(poses.info.path, poses.chosen[0], poses.auto))


@dataclass
class VideoExtraction:
    written: list[Path]  # one .motion.npz per dancer extracted
    soundtrack: Optional[Path]  # the video's sound beside them, None when the video is silent
    poses: VideoPoses

    @property
    def message(self) -> Optional[str]:
        """What the user should know about the other dancers, or None."""
        p = self.poses
        if len(p.people) < 2:
            return None
        if p.auto:
            return (f"{len(p.people)} dancers seen in {p.info.path.name} (numbered 1 to {len(p.people)} from the "
                    f"left); extracted dancer {p.chosen[0]}, the largest and most central "
                    "(--person N picks another, --person all extracts each)")
        return f"{len(p.people)} dancers seen in {p.info.path.name}; extracted {', '.join(map(str, p.chosen))}"


def video_outputs(video: Path, out_dir: Path, person: PersonSpec) -> Optional[list[Path]]:
    """The clip files a single-dancer extraction writes (None for ``--person all``: known after the scan)."""
    key = _person_key(person)
    if key == "all":
        return None
    return [Path(out_dir) / f"{_clip_name(video, int(key) if key.isdigit() else 0, key == 'auto')}.motion.npz"]


def _claim(targets: list[Path], video: Path, claimed: Optional[dict]) -> None:
    """Refuse a file that another input of this run writes (two videos named alike, a video and a clip)."""
    for target in targets:
        if claimed is not None and target in claimed and claimed[target] != video:
            raise OutputError(f"{video}: same name as {claimed[target]} (both would write {target}); "
                              "use separate -o folders")


def _soundtrack(poses: VideoPoses, out_dir: Path, force: bool, outputs=None) -> Path:
    """``<out_dir>/<video>.soundtrack.m4a`` (or .flac): reused when an earlier run wrote it from this very
    video (its tag holds the video's sha256); another video's is refused without --force."""
    from .video import soundtrack_source, write_soundtrack

    base = out_dir / f"{poses.info.path.stem}.soundtrack.m4a"
    target = base if poses.info.audio_codec == "aac" else base.with_suffix(".flac")
    if target.is_file() and not force:
        if soundtrack_source(target) == poses.sha256:
            return target
        raise OutputError(f"{target}: already exists, from another video (use --force to overwrite, or another -o)")
    if outputs is not None:  # written with the clips, as one set
        write_soundtrack(poses.info, outputs.file(target), poses.sha256)
        return target
    return write_soundtrack(poses.info, target, poses.sha256, force=force)


def extract_video(path, out_dir, person: PersonSpec = None, start: Optional[float] = None, end: Optional[float] = None,
                  force: bool = False, progress: StageProgress = None, claimed: Optional[dict] = None) -> VideoExtraction:
    """Write ``<out_dir>/<video>[.pN].motion.npz`` per dancer and the soundtrack beside them.

    ``claimed``: output path -> input, shared by the inputs of one run, so that no input overwrites
    what another one wrote (the outputs written here are added to it)."""
    video, out_dir = Path(path), Path(out_dir)
    planned = video_outputs(video, out_dir, person)
    _claim(planned or [], video, claimed)
    for target in planned or []:
        check_writable(target, force)  # refuse before the work, not after
    poses = read_video(video, person=person, start=start, end=end, progress=progress)
    names = [_clip_name(video, n, poses.auto) for n in poses.chosen]
    targets = [out_dir / f"{name}.motion.npz" for name in names]
    _claim(targets, video, claimed)
    for target in targets:
        check_writable(target, force)
    motions = [poses.motion(k, name=name) for k, name in enumerate(names)]  # all checked before any is written
    from ..outputs import OutputSet

    with OutputSet(force=force) as outputs:  # the clips and their soundtrack appear together, or none of them
        soundtrack = _soundtrack(poses, out_dir, force, outputs) if poses.info.audio_codec else None
        for k, (motion, target) in enumerate(zip(motions, targets)):
            _write_clip(motion, outputs.file(target), poses, k, soundtrack, False)
        outputs.commit()
    written = list(targets)
    if claimed is not None:
        claimed.update({target: video for target in targets})
    return VideoExtraction(written, soundtrack, poses)


def _write_clip(motion, target: Path, poses: VideoPoses, k: int, soundtrack: Optional[Path], force: bool) -> Path:
    from .. import skeleton

    keypoints = np.asarray(motion.poses, np.float32).copy()
    keypoints[..., 1] = -keypoints[..., 1]  # back to pixels, y down, as the pack stores 2D clips
    start = motion.music_offset_s  # the video time of the clip's frame 0 (the dancer's first pose)
    arrays = {
        "keypoints": keypoints,
        "confidence": np.asarray(motion.confidence, np.float32),
        "joint_names": np.array(skeleton.JOINTS),
        "fps": np.float32(motion.fps),
        "image_size": np.asarray(motion.image_size, np.int32),
        "format": np.array(VIDEO_CLIP_FORMAT),
        "source_video": np.array(poses.info.path.name),
        "source_sha256": np.array(poses.sha256),
        "person": np.int32(poses.chosen[k]),
        "start_s": np.float32(start),
    }
    if soundtrack is not None:
        arrays["music_file"] = np.array(soundtrack.name)
        arrays["music_offset_s"] = np.float32(start)
    return save_npz(target, force=force, **arrays)
