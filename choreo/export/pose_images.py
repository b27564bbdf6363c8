"""``pose-images``: the pose drawing (either look) of each frame as a PNG, encoded by a few threads at once."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np

from ..errors import OutputError
from .folders import frame_name
from typing import Optional

from .openpose_draw import pose_frames
from .source import Progress


def _write_images(
    tmp: Path, stem: str, coco: np.ndarray, size: tuple[int, int], progress: Progress, threads: int,
    look: str = "openpose", confidence: Optional[np.ndarray] = None,
) -> int:
    T = len(coco)
    params = [cv2.IMWRITE_PNG_COMPRESSION, 1]
    if hasattr(cv2, "IMWRITE_PNG_FILTER"):  # OpenCV >= 4.11: libpng's adaptive filtering is most of the cost
        params += [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_NONE]

    def encode(item):
        t, frame = item
        ok, data = cv2.imencode(".png", frame, params)
        if not ok:
            raise OutputError(f"frame {t}: could not encode the PNG")
        (tmp / frame_name(stem, t, ".png")).write_bytes(data.tobytes())

    if threads <= 1:
        for t, frame in enumerate(pose_frames(coco, size, look, confidence)):
            encode((t, frame))
            if progress and (t % 100 == 99 or t == T - 1):
                progress(t + 1, T)
        return T
    with ThreadPoolExecutor(threads) as pool:  # OpenCV's PNG encoder and file writes release the GIL
        pending = []
        for t, frame in enumerate(pose_frames(coco, size, look, confidence)):
            pending.append(pool.submit(encode, (t, frame.copy())))
            if len(pending) >= 4 * threads:
                pending.pop(0).result()
            if progress and (t % 100 == 99 or t == T - 1):
                progress(t + 1, T)
        for f in pending:
            f.result()
    return T
