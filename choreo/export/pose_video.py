"""``pose-video``: the pose drawing as an H.264 MP4 (choreo's one encoder, :func:`choreo.video.encode_h264`),
in the BT.709 matrix and tagged so (colour primaries, transfer and matrix bt709, range tv): a player or
frame reader that honours the tags, or assumes BT.709 as players do for HD video, gets the drawing's
colours back (within 2-4 levels: 4:2:0 chroma and x264), not colours shifted by a matrix mismatch.

The OpenPose look is drawn as palette indices (:func:`~.openpose_draw.draw_openpose_indices`), whose
Y, Cb and Cr come from tables, and only inside the box around the dancer: cheaper than converting
every pixel's colour. The dwpose look (resized, so not a palette) is converted pixel by pixel
(:func:`choreo.video.encode.bgr_to_i420_bt709`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator, Optional

import cv2
import numpy as np

from .openpose_draw import OPENPOSE_JOINT_RADIUS, OPENPOSE_STICK_WIDTH, PALETTE_RGB, draw_openpose_indices, pose_frames
from .source import Progress


def _write_video(
    path: Path, coco: np.ndarray, size: tuple[int, int], fps: float, progress: Progress, preset: str,
    look: str = "openpose", confidence: Optional[np.ndarray] = None,
) -> int:
    from ..video import encode_h264

    if look == "openpose":
        frames, i420 = openpose_i420_bt709(coco, size), True
    else:
        frames, i420 = pose_frames(coco, size, look, confidence), False
    return encode_h264(frames, path, size, fps, len(coco), preset=preset, crf=18, progress=progress,
                       progress_every=100, name=path.name, i420=i420, colour="bt709")


def openpose_i420_bt709(coco: np.ndarray, size: tuple[int, int]) -> Iterator[np.ndarray]:
    """COCO-18 keypoints ``(T, 18, 2)`` in pixels -> each frame of the OpenPose look as BT.709 I420 bytes
    (Y; then Cb and Cr of each 2x2 block, the mean of its pixels' own, rounded): the same picture as
    :func:`~.openpose_draw.draw_openpose` converted by :func:`choreo.video.encode.bgr_to_i420_bt709`,
    within a level. One reused buffer: each frame is valid until the next one is made."""
    from ..video.encode import bt709_ycbcr

    w, h = size
    tables = np.zeros((3, 256), np.uint8)
    tables[:, : len(PALETTE_RGB)] = np.clip(np.rint(bt709_ycbcr(PALETTE_RGB)), 0, 255).astype(np.uint8).T
    # Cb and Cr in 1/16 levels: a 2x2 block's mean is taken of these and rounded once at the end
    fine = np.zeros((2, 256), np.uint16)
    fine[:, : len(PALETTE_RGB)] = np.rint(bt709_ycbcr(PALETTE_RGB)[:, 1:] * 16).astype(np.uint16).T
    index = np.zeros((h, w), np.uint8)
    out = np.empty(h * w * 3 // 2, np.uint8)
    y = out[: h * w].reshape(h, w)
    cb = out[h * w : h * w * 5 // 4].reshape(h // 2, w // 2)
    cr = out[h * w * 5 // 4 :].reshape(h // 2, w // 2)
    y[:], cb[:], cr[:] = tables[0, 0], tables[1, 0], tables[2, 0]
    pad = max(OPENPOSE_STICK_WIDTH, OPENPOSE_JOINT_RADIUS) + 3
    box: Optional[tuple[int, int, int, int]] = None
    for t in range(len(coco)):
        if box is not None:  # clear what the last frame drew
            x0, y0, x1, y1 = box
            index[y0:y1, x0:x1] = 0
            y[y0:y1, x0:x1] = tables[0, 0]
            cb[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2] = tables[1, 0]
            cr[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2] = tables[2, 0]
            box = None
        kp = coco[t]
        seen = np.isfinite(kp).all(-1)
        if seen.any():
            draw_openpose_indices(index, kp)
            lo = np.floor(kp[seen].min(0)).astype(int) - pad
            hi = np.ceil(kp[seen].max(0)).astype(int) + pad
            x0, y0 = max(0, int(lo[0])) & ~1, max(0, int(lo[1])) & ~1  # whole 2x2 blocks
            x1, y1 = min(w, (int(hi[0]) + 2) & ~1), min(h, (int(hi[1]) + 2) & ~1)
            if x1 > x0 and y1 > y0:
                box = (x0, y0, x1, y1)
                crop = index[y0:y1, x0:x1]
                y[y0:y1, x0:x1] = cv2.LUT(crop, tables[0])
                half = ((x1 - x0) // 2, (y1 - y0) // 2)
                for plane, table in ((cb, fine[0]), (cr, fine[1])):
                    mean = cv2.resize(cv2.LUT(crop, table), half, interpolation=cv2.INTER_AREA)  # 2x2 means
                    plane[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2] = (mean + 8) >> 4
        yield out
