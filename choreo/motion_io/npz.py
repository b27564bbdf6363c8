"""The data pack's ``.npz`` clips and the ``.motion.npz`` files that :func:`~choreo.motion_io.extract_motion` writes.

A pack clip holds ``keypoints``, ``joint_names``, ``confidence``, ``fps`` (2D pixels y down, or 3D
metres y up); the pack's ``manifest.json`` beside the style folders gives its style and song.
"""

from __future__ import annotations

import functools
import json
import zipfile
from pathlib import Path
from typing import Optional

import numpy as np

from .. import skeleton
from ..errors import MotionError
from ..io_utils import load_numpy, save_npz
from .common import _COUNT_TO_LAYOUT, FPS, MOTION_FORMAT_VERSION, Motion, PathLike, _clip_name, _finish


@functools.lru_cache(maxsize=8)
def _manifest(path: str, mtime: float) -> dict:
    try:
        data = json.loads(Path(path).read_text())
        return {c["file"]: c for c in data.get("clips", []) if isinstance(c, dict) and "file" in c}
    except (OSError, ValueError, TypeError, KeyError):
        return {}


def _manifest_entry(path: Path) -> dict:
    """The pack manifest's entry for ``<pack>/<style>/<id>.npz``, or {}."""
    manifest = path.resolve().parent.parent / "manifest.json"
    if not manifest.is_file():
        return {}
    entry = _manifest(str(manifest), manifest.stat().st_mtime).get(f"{path.parent.name}/{path.name}", {})
    return dict(entry, _root=str(manifest.parent))


def _load_npz(path: Path) -> dict:
    try:
        with load_numpy(path, archive=True) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise MotionError(f"{path}: not a readable .npz file ({exc})") from None


def _read_npz(path: Path, fps: Optional[float]) -> Motion:
    data = _load_npz(path)
    if "poses" in data and "norm_scale" in data:
        return _read_motion_npz(path, data)
    if "keypoints" not in data:
        raise MotionError(
            f"{path}: not a coach clip (.npz without 'keypoints'; keys: {', '.join(sorted(data)) or 'none'})"
        )
    kp = np.asarray(data["keypoints"])
    if kp.ndim != 3 or kp.shape[2] not in (2, 3):
        raise MotionError(f"{path}: 'keypoints' must have shape (T, J, 2|3), got {kp.shape}")
    if "joint_names" in data:
        names = [str(n) for n in np.asarray(data["joint_names"]).reshape(-1)]
    else:
        layout = _COUNT_TO_LAYOUT.get(kp.shape[1])
        if layout is None:
            raise MotionError(f"{path}: no 'joint_names' and {kp.shape[1]} joints match no known layout")
        names = list(skeleton.LAYOUTS[layout])
    conf = data.get("confidence")
    clip_fps = float(np.asarray(data["fps"]).reshape(-1)[0]) if "fps" in data else (fps or FPS)
    image_size = None
    if kp.shape[2] == 2:
        kp = kp.astype(np.float64).copy()
        kp[..., 1] = -kp[..., 1]  # pixels, y down -> y up
        if "image_size" in data:
            w, h = (int(v) for v in np.asarray(data["image_size"]).reshape(-1)[:2])
            image_size = (w, h)
    entry = _manifest_entry(path)
    music, offset = None, 0.0
    if entry.get("audio"):
        candidate = Path(entry["_root"]) / entry["audio"]
        if candidate.is_file():
            music, offset = candidate, float(entry.get("audio_offset_s") or 0.0)
    elif "music_file" in data:  # a clip extracted from a video names its soundtrack beside it
        candidate = path.parent / str(np.asarray(data["music_file"]).reshape(-1)[0])
        if candidate.is_file():
            music = candidate
    if "start_s" in data and not entry.get("audio"):  # a video clip: the video time of frame 0 (and of its soundtrack)
        offset = float(np.asarray(data["start_s"]).reshape(-1)[0])
    return _finish(
        path,
        kp,
        names,
        conf,
        clip_fps,
        "npz-3d" if kp.shape[2] == 3 else ("video-npz" if "source_video" in data else "npz-2d"),
        name=_clip_name(path),
        style=entry.get("style"),
        image_size=image_size,
        beat_times=data.get("beat_times"),
        music=music,
        music_offset_s=offset,
    )


def _read_motion_npz(path: Path, data: dict) -> Motion:
    """A ``.motion.npz`` written by :func:`extract_motion` -> Motion (denormalised to source units)."""
    version = int(np.asarray(data.get("format_version", 0)).reshape(-1)[0])
    if version != MOTION_FORMAT_VERSION:
        raise MotionError(f"{path}: motion format version {version}, this choreo reads {MOTION_FORMAT_VERSION} (extract it again)")
    normed = np.asarray(data["poses"], dtype=np.float32)
    if normed.ndim != 3 or normed.shape[1:] != (skeleton.NUM_JOINTS, 2):
        raise MotionError(f"{path}: 'poses' must have shape (T, 21, 2), got {normed.shape}")
    params = skeleton.NormParams(scale=float(data["norm_scale"]), root_trajectory=data["norm_root_trajectory"])
    poses = skeleton.denormalize(normed, params)
    text = lambda k: str(np.asarray(data[k]).reshape(-1)[0]) if k in data and np.asarray(data[k]).size else None  # noqa: E731
    size = data.get("image_size")
    return Motion(
        poses=poses,
        confidence=np.asarray(data.get("confidence", np.ones(normed.shape[:2])), dtype=np.float32),
        fps=float(np.asarray(data.get("fps", FPS))),
        joints3d=np.asarray(data["joints3d"], dtype=np.float32) if "joints3d" in data else None,
        estimated=np.asarray(data.get("estimated", np.zeros(skeleton.NUM_JOINTS, bool)), dtype=bool),
        beat_times=np.asarray(data["beat_times"], dtype=np.float32) if "beat_times" in data else None,
        name=text("name") or _clip_name(path),
        source="motion-npz",
        style=text("style") or None,
        image_size=tuple(int(v) for v in np.asarray(size).reshape(-1)[:2]) if size is not None else None,
    )


def write_motion_features(motion: Motion, out_path: PathLike, force: bool = False) -> Path:
    """Write a Motion in model space as a ``.motion.npz`` (atomic; refuses to overwrite unless ``force``).

    Keys: ``poses (T, 21, 2)`` model space, ``confidence (T, 21)``, ``fps``, ``norm_scale``,
    ``norm_root_trajectory (T, 2)``, ``joint_names (21,)``, ``estimated (21,)``, ``name``, ``source``,
    ``style`` ("" if unknown), ``format_version``; and when known ``beat_times (B,)``, ``joints3d
    (T, 21, 3)`` (metres, for yaw augmentation), ``image_size (2,)``.
    """
    normed, params = skeleton.normalize(motion.poses, fps=motion.fps)
    norm = params.to_dict()
    arrays = {
        "poses": normed.astype(np.float32),
        "confidence": motion.confidence.astype(np.float32),
        "fps": np.float32(motion.fps),
        "norm_scale": np.float32(norm["scale"]),
        "norm_root_trajectory": norm["root_trajectory"],
        "joint_names": np.array(skeleton.JOINTS),
        "estimated": np.asarray(motion.estimated, dtype=bool),
        "name": np.array(motion.name),
        "source": np.array(motion.source),
        "style": np.array(motion.style or ""),
        "format_version": np.int32(MOTION_FORMAT_VERSION),
    }
    if motion.beat_times is not None:
        arrays["beat_times"] = np.asarray(motion.beat_times, dtype=np.float32)
    if motion.joints3d is not None:
        arrays["joints3d"] = np.asarray(motion.joints3d, dtype=np.float32)
    if motion.image_size is not None:
        arrays["image_size"] = np.asarray(motion.image_size, dtype=np.int32)
    return save_npz(out_path, force=force, **arrays)
