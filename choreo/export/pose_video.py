"""``pose-video``: the OpenPose drawing as an H.264 MP4 (choreo's one encoder, :func:`choreo.video.encode_h264`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .openpose_draw import openpose_frames
from .source import Progress


def _write_video(
    path: Path, coco: np.ndarray, size: tuple[int, int], fps: float, progress: Progress, preset: str
) -> int:
    from ..video import encode_h264

    return encode_h264(openpose_frames(coco, size), path, size, fps, len(coco), preset=preset, crf=18,
                       progress=progress, progress_every=100, name=path.name)
