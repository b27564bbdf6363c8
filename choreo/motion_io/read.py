"""Reading any clip (:func:`read_motion` picks the format from the path), finding clips in folders, and
extracting them to ``.motion.npz`` files."""

from __future__ import annotations

import json
import os
import re
import zipfile
from pathlib import Path
from typing import Optional

import numpy as np

from ..errors import ChoreoError, MotionError
from ..io_utils import check_writable
from ..pose.video import is_video
from .bvh import _read_bvh
from .common import MOTION_SUFFIX, Motion, PathLike, Progress, _clip_name
from .npy import _read_npy
from .npz import _read_npz, write_motion_features
from .openpose import _openpose_files, _read_openpose


def read_motion(path: PathLike, layout: Optional[str] = None, fps: Optional[float] = None,
                trim_start: Optional[float] = None, trim_end: Optional[float] = None, person=None) -> Motion:
    """:func:`_read_motion`, then calibration frames cut: a BVH's opening (or closing) T-pose is detected
    and trimmed; ``trim_start``/``trim_end`` seconds override the detection (0 keeps every frame), and
    trim clips of any format. ``person`` picks the dancer of a video (default: the largest and most
    central; ``N``: the N-th from the left)."""
    if is_video(path):
        from ..pose.clip import read_video_motion

        motion = read_video_motion(path, person=person)
    else:
        motion = _gated(_read_motion, path, layout, fps)
    detect = Path(path).suffix.lower() == ".bvh"
    if detect or trim_start is not None or trim_end is not None:
        from .calibration import trim_motion

        motion = trim_motion(motion, trim_start, trim_end, detect=detect)
    return motion


def _gated(read, path, *args) -> Motion:
    """``read(path, *args)`` behind the input gate: a FIFO, device or oversized text file is refused before it
    is opened, and whatever the reader raises names the file in one line (a BVH nested 5000 levels deep, an
    unreadable file, a clip that would expand beyond the frame cap)."""
    from ..inputs import MAX_TEXT_BYTES, check_file
    from ..messages import describe_failure

    path = Path(path)
    if os.path.lexists(path) and not path.is_dir():
        text = path.suffix.lower() in (".bvh", ".json", ".csv", ".txt")
        check_file(path, MotionError, MAX_TEXT_BYTES if text else None, what="clip")
    try:
        return read(path, *args)
    except ChoreoError as exc:
        if str(exc).startswith(str(path)):
            raise
        raise type(exc)(f"{path}: {exc}") from None
    except (OSError, RecursionError, MemoryError, UnicodeError) as exc:
        raise MotionError(describe_failure(exc, path)) from None


def _read_motion(path: PathLike, layout: Optional[str] = None, fps: Optional[float] = None) -> Motion:
    """Read one coach clip -> :class:`Motion` (21 joints, 30 fps, y up, gaps filled).

    ``path``: a pack ``.npz`` (2D pixels or 3D metres) or a ``.motion.npz`` of :func:`extract_motion`;
    an OpenPose output folder (``*_keypoints.json`` per frame) or one OpenPose ``.json``; a ``.bvh``;
    a ``.npy`` array ``(T, J, 2|3)``. ``layout`` names the joint order of a ``.npy``: ``choreo21``
    (default for 21 joints; what ``choreo generate`` writes: x, y up), ``body25``, ``coco17``,
    ``coco18``, ``mpi15`` (image pixels, y down; a third column is the detector score); without it the
    layout is guessed from the joint count. ``fps``: the frame rate of sources that do not state one
    (OpenPose, .npy: default 30); it overrides a BVH's frame time. Other rates are resampled to 30 fps.

    BVH joint names are matched to the choreo vocabulary (Left/Right, L/R prefixes, Blender .L/.R,
    ``mixamorig:``): UpLeg/Thigh = hip, Leg/Knee/Shin = knee, Foot/Ankle = ankle, ToeBase/Toe = toe,
    Arm/UpperArm = shoulder joint (a ``*Shoulder`` is the clavicle when an ``*Arm`` exists, else the
    shoulder), ForeArm/Elbow = elbow, Hand/Wrist = wrist, HandMiddle1/FingerBase = hand; the end site
    of a hand or foot stands in for the hand/toe when none is named; MidHip = mean of the hips. Units
    (m, cm, mm, inches) are guessed from the leg length and converted to metres.
    """
    path = Path(path)
    if not path.exists():
        raise MotionError(f"{path}: no such file or folder")
    if fps is not None and (not np.isfinite(fps) or fps <= 0):
        raise MotionError(f"{path}: --fps must be > 0, got {fps}")
    if path.is_dir():
        if _openpose_files(path):
            return _read_openpose(path, fps)
        raise MotionError(f"{path}: a folder, but not an OpenPose output folder (no '*_keypoints.json' files)")
    suffix = path.suffix.lower()
    try:
        if suffix == ".npz":
            return _read_npz(path, fps)
        if suffix == ".npy":
            return _read_npy(path, layout, fps)
        if suffix == ".bvh":
            return _read_bvh(path, fps)
        if suffix == ".json":
            return _read_openpose(path, fps)
    except MemoryError:
        raise MotionError(f"{path}: too large to read into memory") from None
    from ..pose.video import IMAGE_SUFFIXES

    if suffix in IMAGE_SUFFIXES:
        raise MotionError(f"{path}: a still image, not a dance (give a video, or a clip of poses)")
    raise MotionError(
        f"{path}: unknown motion format {suffix or '(no extension)'!r} "
        "(expected a video (.mp4, .mov, .webm, .mkv, .avi), .npz, .npy, .bvh, an OpenPose .json or an OpenPose output folder)"
    )


def _looks_like_clip(path: Path) -> bool:
    """Cheap check that a file in a folder scan is a clip (broken files count, so they get reported)."""
    suffix = path.suffix.lower()
    if not path.is_file():  # a FIFO or device named like a clip: listed (and refused when read), never opened here
        return suffix in (".npz", ".npy", ".bvh", ".json")
    try:
        from ..pose.video import VIDEO_SUFFIXES

        if suffix in VIDEO_SUFFIXES:
            return True
        if suffix == ".bvh":
            return True
        if suffix == ".npz":
            with zipfile.ZipFile(path) as z:
                keys = {n[:-4] for n in z.namelist()}
            return "keypoints" in keys or "poses" in keys
        if suffix == ".npy":
            shape = np.load(path, mmap_mode="r", allow_pickle=False).shape  # reads the header only
            return len(shape) == 3 and shape[2] in (2, 3)
        if suffix == ".json":
            if path.stat().st_size > 50_000_000:
                return False
            data = json.loads(path.read_text())
            return isinstance(data, dict) and isinstance(data.get("people"), list)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, UnicodeDecodeError):
        return suffix in (".npz", ".npy")  # a broken array file: include it so the failure is reported
    return False


def find_motion_inputs(path: PathLike, once: bool = True) -> list[Path]:
    """The clips under ``path``: a file -> [file]; an OpenPose folder -> [folder]; a folder -> every clip
    inside it (recursively, sorted: videos, .npz/.npy that hold keypoints, .bvh, OpenPose .json files and
    OpenPose output folders). Hidden files and folders are skipped, and with ``once`` (for styles and
    training) so is a clip whose extracted ``.motion.npz`` is beside it: the dance would count twice.
    A missing path raises MotionError.
    """
    path = Path(path)
    if not path.exists():
        raise MotionError(f"{path}: no such file or folder")
    if path.is_file():
        return [path]
    if not path.is_dir():
        from ..inputs import check_file

        check_file(path, MotionError, what="clip")  # a FIFO or device: one line, never opened
    if _openpose_files(path):
        return [path]
    found: list[Path] = []
    for root, dirs, files in os.walk(path):
        root_path = Path(root)
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        if root_path != path and _openpose_files(root_path):
            found.append(root_path)
            dirs[:] = []
            continue
        for name in sorted(files):
            f = root_path / name
            if not name.startswith(".") and _looks_like_clip(f):
                found.append(f)
    return sorted(without_extracted_sources(found) if once else found)


_PERSON_CLIP = re.compile(r"\.p\d+$")


def without_extracted_sources(found: list[Path]) -> list[Path]:
    """A clip whose extraction sits beside it (``x.bvh`` or ``x.mp4`` with ``x.motion.npz``, a video with
    ``x.p2.motion.npz``, an OpenPose folder ``x/`` with ``x.motion.npz``) counts once, as the extracted
    file: that is the one the user made (a chosen dancer, trimmed), and the same dance twice would
    weigh double in a style or a training set."""
    clips: set[tuple[Path, str]] = set()  # (folder, stem) of every x.motion.npz
    dancers: set[tuple[Path, str]] = set()  # (folder, video stem) of every x.pN.motion.npz
    for p in found:
        if p.name.endswith(MOTION_SUFFIX):
            stem = p.name[: -len(MOTION_SUFFIX)]
            clips.add((p.parent, stem))
            if _PERSON_CLIP.search(stem):
                dancers.add((p.parent, _PERSON_CLIP.sub("", stem)))

    def superseded(p: Path) -> bool:
        key = (p.parent, _clip_name(p))
        return key in clips or (key in dancers and is_video(p))

    return [p for p in found if p.name.endswith(MOTION_SUFFIX) or not superseded(p)]


def motion_output_path(clip: Path, out_dir: PathLike) -> Path:
    """``<out_dir>/<clip name>.motion.npz``."""
    return Path(out_dir) / f"{_clip_name(clip)}{MOTION_SUFFIX}"


def extract_motion(
    path: PathLike,
    out_dir: PathLike,
    force: bool = False,
    layout: Optional[str] = None,
    fps: Optional[float] = None,
    progress: Progress = None,
    trim_start: Optional[float] = None,
    trim_end: Optional[float] = None,
    person=None,
    start: Optional[float] = None,
    end: Optional[float] = None,
) -> tuple[list[Path], list[tuple[str, str]]]:
    """Write ``<out_dir>/<clip name>.motion.npz`` (model space) for every clip of :func:`find_motion_inputs`.

    Returns ``(written, failures)``: the paths written and ``(clip, reason)`` for every clip that could
    not be read or written (an existing output without ``force`` is a failure; two clips with the same
    name in one call are a failure for the second). A clip that fails does not stop the others. When
    ``path`` is a single file (or OpenPose folder), its failure is raised as the MotionError/OutputError
    instead. A folder without any clip raises MotionError. ``progress(done, total)`` after each clip.
    Videos are extracted by :func:`choreo.pose.clip.extract_video` (``person``, ``start``, ``end``).
    """
    path = Path(path)
    clips = find_motion_inputs(path, once=False)  # re-extracting a clip is what --force is for
    single = path.is_file() or clips == [path]
    if not clips:
        raise MotionError(f"{path}: no motion clips found (videos, .npz, .npy, .bvh, OpenPose .json or folders)")
    written: list[Path] = []
    failures: list[tuple[str, str]] = []
    seen: dict[Path, Path] = {}
    for i, clip in enumerate(clips):
        out_path = motion_output_path(clip, out_dir)
        try:
            if is_video(clip):
                from ..pose.clip import extract_video

                written.extend(extract_video(clip, out_dir, person=person, start=start, end=end, force=force,
                                             claimed=seen).written)
            else:
                if out_path in seen:
                    raise MotionError(f"{clip}: same clip name as {seen[out_path]} (both would write {out_path.name})")
                check_writable(out_path, force)
                motion = read_motion(clip, layout=layout, fps=fps, trim_start=trim_start, trim_end=trim_end)
                written.append(write_motion_features(motion, out_path, force=force))
                seen[out_path] = clip
        except Exception as exc:  # noqa: BLE001 - a clip's failure, whatever it is, is that clip's line
            if single and isinstance(exc, ChoreoError):
                raise
            if single:
                from ..messages import describe_failure

                raise MotionError(describe_failure(exc, clip)) from None
            from ..messages import describe_failure

            failures.append((str(clip), describe_failure(exc, clip)))
        if progress:
            progress(i + 1, len(clips))
    return written, failures
