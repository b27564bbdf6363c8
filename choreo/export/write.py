"""``export_dance``: one dance to one format's folder, with ``choreo/export.json`` (the dance's metadata, size,
fps, transform), and the way back to model space (:func:`read_provenance`, :func:`to_model_space`).

The record sits in a subfolder so that tools which take every ``*.json`` (or every file) of the folder as a
frame (Pose2Sim lists ``*.json``) see only the frames; folders written before kept it as ``export.json`` at
the top, and :func:`read_provenance` reads either."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence, Union

import numpy as np

from .. import __version__, skeleton
from ..errors import OutputError
from .folders import atomic_folder, check_folder_writable, export_folder
from .keypoints import DERIVED_CONFIDENCE, ESTIMATED_CONFIDENCE, OPENPOSE_LAYOUTS, joint_confidence, openpose_keypoints
from .openpose_draw import LOOK_DESCRIPTIONS, LOOKS
from .openpose_json import _write_openpose
from .pixels import DEFAULT_MARGIN, DEFAULT_SIZE, Transform, fit_transform, parse_size
from .pose_images import _write_images
from .pose_video import _write_video
from .source import DanceSource, PathLike, Progress, load_dance
from .table import _write_table

FORMATS: tuple[str, ...] = ("openpose-json", "pose-images", "pose-video", "csv", "json")
EXPORT_FORMAT_VERSION = 1
PROVENANCE_NAME = "choreo/export.json"  # relative to the export folder
LEGACY_PROVENANCE_NAME = "export.json"  # where choreo < issue 20 wrote it


@dataclass
class ExportResult:
    folder: Path
    files: int
    frames: int
    transform: Transform
    notes: list


def export_dance(
    dance: Union[PathLike, DanceSource],
    fmt: str,
    out_dir: Optional[PathLike] = None,
    size: Union[str, Sequence[int]] = DEFAULT_SIZE,
    margin: float = DEFAULT_MARGIN,
    layout: str = "body25",
    fps: Optional[float] = None,
    travel: bool = False,
    force: bool = False,
    progress: Progress = None,
    threads: int = 2,
    preset: str = "ultrafast",
    look: str = "openpose",
) -> ExportResult:
    """Export one dance (a path, see :func:`load_dance`, or a :class:`DanceSource`) to
    ``<out_dir>/<stem>-<fmt>/`` (complete or absent) with ``choreo/export.json`` (:data:`PROVENANCE_NAME`).
    ``out_dir`` None: beside the dance (the folder of its file; the current folder for a
    :class:`DanceSource` without a path), as ``choreo export`` and ``choreo generate --export`` do.

    ``fmt``: one of :data:`FORMATS`. ``size`` (w, h) or 'WxH'; ``margin`` a fraction of the frame;
    ``layout`` body25 or coco18 (openpose-json); ``fps`` resamples (default: the dance's own);
    ``travel`` adds the source's floor travel back (a note says so when the source has none).
    ``threads``: PNG encoders at once (pose-images); ``preset``: the x264 preset of pose-video
    (ultrafast: a stick figure on black stays small, and a 3-minute dance encodes in seconds).
    ``look`` (pose-images, pose-video): "openpose", ControlNet's annotator drawing, or "dwpose",
    MimicMotion's DWPose drawing (:data:`~choreo.export.openpose_draw.LOOK_DESCRIPTIONS`).
    """
    if fmt not in FORMATS:
        raise OutputError(f"unknown export format {fmt!r} (choose {', '.join(FORMATS)})")
    if layout not in OPENPOSE_LAYOUTS:
        raise OutputError(f"unknown layout {layout!r} (choose {', '.join(OPENPOSE_LAYOUTS)})")
    if look not in LOOKS:
        raise OutputError(f"unknown look {look!r} (choose {', '.join(LOOKS)})")
    w, h = parse_size(size)
    if fps is not None and not (math.isfinite(fps) and 1 <= fps <= 240):
        raise OutputError(f"--fps must be between 1 and 240, got {fps}")
    src = dance if isinstance(dance, DanceSource) else load_dance(dance)
    if out_dir is None:
        out_dir = src.path.parent if src.path is not None else Path(".")
    folder = export_folder(out_dir, src.name, fmt)
    check_folder_writable(folder, force)
    notes = list(src.notes)
    poses = np.asarray(src.poses, dtype=np.float64)
    used_travel = False
    if travel:
        if src.travel is None:
            notes.append(f"{src.name}: the dance has no floor travel to restore (exported without it)")
        else:
            poses = poses + np.asarray(src.travel, dtype=np.float64)[:, None, :]
            used_travel = True
    conf = joint_confidence(src)
    out_fps = float(fps) if fps is not None else float(src.fps)
    if abs(out_fps - src.fps) > 1e-6:
        poses = skeleton.resample(poses, src.fps, out_fps).astype(np.float64)
        conf = skeleton.resample(conf, src.fps, out_fps)
        conf = np.where(np.isfinite(poses).all(-1), conf, 0.0)
    transform = fit_transform(poses, (w, h), margin)
    pixels = transform.to_pixels(poses)
    stem = src.name
    provenance = {
        "format": "choreo-export",
        "export_format_version": EXPORT_FORMAT_VERSION,
        "choreo_version": __version__,
        "export_format": fmt,
        "source": str(src.path.resolve()) if src.path is not None else None,
        "source_metadata": src.metadata,
        "size": [w, h],
        "margin": margin,
        "fps": out_fps,
        "source_fps": float(src.fps),
        "frames": int(len(poses)),
        "travel": used_travel,
        "transform": transform.to_dict(),
    }
    if fmt == "openpose-json":
        provenance.update(
            layout=layout,
            hands="hand_*_keypoints_2d: point 9 (middle-finger knuckle) is choreo's hand, the other points 0",
            confidence={"pose_keypoints_2d": "1.0 for every point written (the ControlNet loader drops points below 1.0), "
                                             "0 for a missing one",
                        "choreo_pose_confidence": {"joint": "the dance's (1.0 for a generated dance)",
                                                   "estimated_joint": ESTIMATED_CONFIDENCE,
                                                   "derived_point_factor": DERIVED_CONFIDENCE, "missing": 0.0}},  # fmt: skip
        )
    if fmt in ("pose-images", "pose-video"):
        provenance["look"] = look
        provenance["drawing"] = LOOK_DESCRIPTIONS[look]
    if fmt == "pose-video":
        provenance["colour"] = "BT.709 matrix, tv range; tagged bt709 (primaries, transfer, matrix) and tv"
    with atomic_folder(folder, force) as tmp:
        if fmt == "openpose-json":
            files = _write_openpose(tmp, stem, pixels, conf, layout, (w, h), progress)
        elif fmt in ("pose-images", "pose-video"):
            coco, coco_conf, _ = openpose_keypoints(pixels, conf, "coco18")
            if fmt == "pose-images":
                files = _write_images(tmp, stem, coco, (w, h), progress, threads, look, coco_conf)
            else:
                files = _write_video(tmp / f"{stem}.mp4", coco, (w, h), out_fps, progress, preset, look, coco_conf)
        else:
            files = _write_table(tmp, stem, fmt, pixels, conf, out_fps, (w, h))
        provenance["files"] = files
        record = tmp / PROVENANCE_NAME
        record.parent.mkdir()
        record.write_text(json.dumps(provenance, indent=2) + "\n")
    return ExportResult(folder, files, int(len(poses)), transform, notes)


def read_provenance(folder: PathLike) -> dict:
    """The ``choreo/export.json`` of an export folder, or the ``export.json`` of an older one (OutputError
    if it has neither)."""
    path = Path(folder) / PROVENANCE_NAME
    if not path.is_file() and (Path(folder) / LEGACY_PROVENANCE_NAME).is_file():
        path = Path(folder) / LEGACY_PROVENANCE_NAME
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise OutputError(f"{path}: not a readable export record ({exc})") from None


def to_model_space(pixels: np.ndarray, provenance: dict) -> np.ndarray:
    """Pixel coordinates (y down) of an export -> model space, with the transform its record holds."""
    return Transform.from_dict(provenance["transform"]).to_model(pixels)
