"""The OpenPose drawing of COCO-18 keypoints, in two looks: pose images and pose video.

* ``openpose`` (the default): the drawing of today's ControlNet OpenPose annotators (:func:`draw_openpose`).
* ``dwpose``: the drawing of MimicMotion's DWPose pipeline (also easy_dwpose's ``mimic_motion`` drawer),
  which MimicMotion-style video models were trained on (:func:`draw_dwpose`).

Only the published constants, the order of the drawing and its rules are taken from those projects; the
code here is choreo's own.
"""

from __future__ import annotations

import math
from typing import Iterator, Optional, Sequence

import cv2
import numpy as np

# The COCO-18 drawing of today's ControlNet OpenPose annotators (controlnet_aux >= 0.0.4 ``draw_bodypose``,
# comfyui_controlnet_aux, sd-webui-controlnet and the ControlNet 1.1 annotator since 2023-03-27; the scheme
# comes from CMU OpenPose via Hzzone/pytorch-openpose): one colour per keypoint (RGB, keypoint i's dot has
# colour i), 17 limbs given as 1-based COCO-18 keypoint pairs (limb i in colour i). The limbs go first, each a
# filled ellipse of half-length |a - b| / 2 and half-width 4 px ("stickwidth") in its colour dimmed to 60 %
# (each channel ``int(c * 0.6)``, opaque: a later limb covers an earlier one), then the joint dots of radius
# 4 in full colour on top. (ControlNet 1.0 drew the dots first and blended each limb 60 % over them.)
OPENPOSE_COLORS: tuple[tuple[int, int, int], ...] = (
    (255, 0, 0), (255, 85, 0), (255, 170, 0), (255, 255, 0), (170, 255, 0), (85, 255, 0), (0, 255, 0),
    (0, 255, 85), (0, 255, 170), (0, 255, 255), (0, 170, 255), (0, 85, 255), (0, 0, 255), (85, 0, 255),
    (170, 0, 255), (255, 0, 255), (255, 0, 170), (255, 0, 85),
)  # fmt: skip
#: The 17 drawn limbs as 0-based COCO-18 index pairs (the scheme's 1-based list minus one).
OPENPOSE_LIMBS: tuple[tuple[int, int], ...] = tuple(
    (a - 1, b - 1)
    for a, b in (
        (2, 3), (2, 6), (3, 4), (4, 5), (6, 7), (7, 8), (2, 9), (9, 10), (10, 11), (2, 12), (12, 13),
        (13, 14), (2, 1), (1, 15), (15, 17), (1, 16), (16, 18),
    )
)  # fmt: skip
OPENPOSE_STICK_WIDTH = 4  # half-width of a limb ellipse, pixels
OPENPOSE_JOINT_RADIUS = 4  # joint dot radius, pixels
OPENPOSE_LIMB_ALPHA = 0.6  # a limb is drawn in its colour times this (each channel truncated), opaque

# The ``dwpose`` look: MimicMotion's ``draw_pose`` of DWPose keypoints (Tencent/MimicMotion
# mimicmotion/dwpose/util.py; easy_dwpose's draw/mimic_motion.py is the same drawing). Its rules:
#   * the picture is drawn on a canvas scaled so that its shorter side is DWPOSE_REFERENCE_SIDE pixels (2160),
#     with the same 4-px sticks and dots, then resized to the frame with OpenCV's bilinear resize: at
#     512 px the sticks are under 2 px wide;
#   * the same 18 colours and 17 limbs, but the colour list is written into a canvas that the pipeline then
#     converts from BGR to RGB: red and blue swapped against the OpenPose look (the nose is blue);
#   * brightness by confidence: a limb in its colour times the product of its two keypoints' scores
#     (each channel truncated), then dimmed to 60 % as above; a dot in its colour times its score;
#   * a keypoint with score <= DWPOSE_MIN_SCORE (0.3) is not drawn, nor a limb that has one;
#   * MimicMotion also draws DWPose's hands (21 points each) and face (68): choreo has neither (one
#     point per hand), so they are not drawn.
DWPOSE_REFERENCE_SIDE = 2160
DWPOSE_MIN_SCORE = 0.3
LOOKS: tuple[str, ...] = ("openpose", "dwpose")
LOOK_DESCRIPTIONS = {
    "openpose": "ControlNet annotator OpenPose COCO-18 scheme (limbs first, 4 px sticks dimmed to 60 %; 4 px dots on top)",
    "dwpose": "MimicMotion's DWPose drawing (4 px sticks and dots at a 2160-px shorter side, resized; red and blue "
              "swapped against OpenPose; limbs and dots dimmed by confidence; keypoints with confidence <= 0.3 not drawn)",
}

_COLORS_BGR = [tuple(int(v) for v in c[::-1]) for c in OPENPOSE_COLORS]
_LIMB_COLORS = [tuple(int(float(v) * OPENPOSE_LIMB_ALPHA) for v in c) for c in OPENPOSE_COLORS]
_LIMB_COLORS_BGR = [c[::-1] for c in _LIMB_COLORS]


def _fractions(keypoints: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Pixels of a ``size`` (w, h) frame -> fractions of it: the coordinates the ControlNet loaders and
    DWPose hand to their drawers."""
    return np.asarray(keypoints, dtype=np.float64) / np.array([size[0], size[1]], dtype=np.float64)


def _draw(canvas: np.ndarray, fractions: np.ndarray, present: np.ndarray, dots: Sequence, limbs: Sequence,
          stick: int = OPENPOSE_STICK_WIDTH, radius: int = OPENPOSE_JOINT_RADIUS) -> np.ndarray:
    """The scheme's geometry: limb ellipses first (limb i in ``limbs[i]``, where both keypoints are
    ``present``), then the dots (keypoint i in ``dots[i]``). The arithmetic is the annotators': keypoints
    as fractions of the frame times the canvas size, the length the square root of the sum of squares,
    and centres, half-length and angle truncated to whole pixels and degrees. The colours may be scalars,
    for a one-channel canvas."""
    h, w = canvas.shape[:2]
    kp = fractions * np.array([float(w), float(h)])
    for i, (a, b) in enumerate(OPENPOSE_LIMBS):
        if not (present[a] and present[b]):
            continue
        (xa, ya), (xb, yb) = (float(v) for v in kp[a]), (float(v) for v in kp[b])
        half_length = int(((xa - xb) ** 2 + (ya - yb) ** 2) ** 0.5 / 2)
        angle = int(math.degrees(math.atan2(ya - yb, xa - xb)))
        centre = (int((xa + xb) / 2), int((ya + yb) / 2))
        cv2.fillConvexPoly(canvas, cv2.ellipse2Poly(centre, (half_length, stick), angle, 0, 360, 1), limbs[i])
    for i in np.flatnonzero(present):
        cv2.circle(canvas, (int(kp[i, 0]), int(kp[i, 1])), radius, dots[i], thickness=-1)
    return canvas


def draw_openpose(canvas: np.ndarray, keypoints: np.ndarray, bgr: bool = True) -> np.ndarray:
    """Draw COCO-18 ``keypoints (18, 2)`` (pixels, y down; NaN = missing) on ``canvas (H, W, 3)`` uint8 in
    place, with the ControlNet annotator's scheme (see :data:`OPENPOSE_COLORS`); returns the canvas.

    ``bgr``: the canvas is BGR (OpenCV's order; PNG and video writers); else RGB. As the annotator,
    coordinates are truncated to whole pixels, the limbs go first (dimmed, opaque) and the dots on top.
    """
    h, w = canvas.shape[:2]
    frac = _fractions(keypoints, (w, h))
    return _draw(canvas, frac, np.isfinite(frac).all(-1), _COLORS_BGR if bgr else OPENPOSE_COLORS,
                 _LIMB_COLORS_BGR if bgr else _LIMB_COLORS)


# The OpenPose look as palette indices: 0 black, 1-18 the dots, 19-35 the dimmed limbs. Drawn into one
# channel, the same pixels as :func:`draw_openpose` (the shapes are opaque and not anti-aliased), which
# the pose video turns into Y, Cb, Cr by table lookup instead of converting every pixel's colour.
PALETTE_RGB = np.array([(0, 0, 0), *OPENPOSE_COLORS, *_LIMB_COLORS], dtype=np.uint8)
_INDEX_DOTS = [1 + i for i in range(18)]
_INDEX_LIMBS = [19 + i for i in range(len(OPENPOSE_LIMBS))]


def draw_openpose_indices(canvas: np.ndarray, keypoints: np.ndarray) -> np.ndarray:
    """:func:`draw_openpose` into a one-channel ``canvas (H, W)`` of :data:`PALETTE_RGB` indices."""
    h, w = canvas.shape[:2]
    frac = _fractions(keypoints, (w, h))
    return _draw(canvas, frac, np.isfinite(frac).all(-1), _INDEX_DOTS, _INDEX_LIMBS)


def _dwpose_scale(size: tuple[int, int]) -> tuple[int, int]:
    """(width, height) of the reference canvas for a ``size`` (w, h) frame: its shorter side 2160 px."""
    w, h = size
    side = min(w, h)
    ratio = DWPOSE_REFERENCE_SIDE / side if side != DWPOSE_REFERENCE_SIDE else 1
    return int(w * ratio), int(h * ratio)


def _dwpose_colours(confidence: np.ndarray, bgr: bool) -> tuple[list, list, np.ndarray]:
    """(dot colours, limb colours, present) of the dwpose look for 18 confidences: the colour list goes
    into the canvas as it is for a BGR canvas (MimicMotion's BGR -> RGB swap), reversed for an RGB one.
    The scores are float32, as DWPose's are, and each channel is truncated."""
    conf = np.nan_to_num(np.asarray(confidence, dtype=np.float32))
    present = conf > DWPOSE_MIN_SCORE
    order = (lambda c: c) if bgr else (lambda c: c[::-1])
    dots = [order(tuple(int(np.float32(v) * conf[i]) for v in OPENPOSE_COLORS[i])) for i in range(18)]
    limbs = []
    for i, (a, b) in enumerate(OPENPOSE_LIMBS):
        alpha = conf[a] * conf[b]
        limbs.append(order(tuple(int(float(int(np.float32(v) * alpha)) * OPENPOSE_LIMB_ALPHA) for v in OPENPOSE_COLORS[i])))
    return dots, limbs, present


class DWPoseDrawer:
    """The ``dwpose`` look for frames of one size: keeps its 2160-px reference canvas between frames (and
    clears only what the last frame drew)."""

    def __init__(self, size: tuple[int, int]):
        self.size = (int(size[0]), int(size[1]))
        self.big_size = _dwpose_scale(self.size)
        self.big = np.zeros((self.big_size[1], self.big_size[0], 3), np.uint8)
        self.dirty: Optional[tuple[int, int, int, int]] = None

    def draw(self, canvas: np.ndarray, keypoints: np.ndarray, confidence: np.ndarray, bgr: bool = True) -> np.ndarray:
        """Draw COCO-18 ``keypoints (18, 2)`` (pixels of the frame) with their ``confidence (18,)`` into
        ``canvas (H, W, 3)`` (replacing it); returns the canvas."""
        w, h = self.size
        bw, bh = self.big_size
        if self.dirty is not None:
            x0, y0, x1, y1 = self.dirty
            self.big[y0:y1, x0:x1] = 0
        frac = _fractions(keypoints, (w, h))  # DWPose's coordinates: _draw puts them on the reference canvas
        dots, limbs, present = _dwpose_colours(confidence, bgr)
        present &= np.isfinite(frac).all(-1)
        _draw(self.big, frac, present, dots, limbs)
        big_kp = frac * np.array([float(bw), float(bh)])
        if present.any():
            pad = max(OPENPOSE_STICK_WIDTH, OPENPOSE_JOINT_RADIUS) + 3
            lo = np.floor(big_kp[present].min(0)).astype(int) - pad
            hi = np.ceil(big_kp[present].max(0)).astype(int) + pad
            self.dirty = (max(0, lo[0]), max(0, lo[1]), min(bw, hi[0]), min(bh, hi[1]))
        else:
            self.dirty = None
        cv2.resize(self.big, (w, h), dst=canvas, interpolation=cv2.INTER_LINEAR)
        return canvas


def draw_dwpose(canvas: np.ndarray, keypoints: np.ndarray, confidence: np.ndarray, bgr: bool = True) -> np.ndarray:
    """Draw COCO-18 ``keypoints (18, 2)`` with ``confidence (18,)`` on ``canvas (H, W, 3)`` in the
    ``dwpose`` look (see :data:`DWPOSE_REFERENCE_SIDE`), replacing what it held; returns the canvas."""
    h, w = canvas.shape[:2]
    return DWPoseDrawer((w, h)).draw(canvas, keypoints, confidence, bgr)


def pose_frames(coco: np.ndarray, size: tuple[int, int], look: str = "openpose",
                confidence: Optional[np.ndarray] = None) -> Iterator[np.ndarray]:
    """COCO-18 keypoints ``(T, 18, 2)`` in pixels (+ ``confidence (T, 18)`` for the dwpose look) -> each
    frame drawn on black (BGR; one reused canvas)."""
    w, h = size
    canvas = np.zeros((h, w, 3), dtype=np.uint8)
    if look == "dwpose":
        drawer = DWPoseDrawer(size)
        conf = np.ones(coco.shape[:2]) if confidence is None else confidence
        for t in range(len(coco)):
            yield drawer.draw(canvas, coco[t], conf[t])
        return
    for t in range(len(coco)):
        canvas[:] = 0
        yield draw_openpose(canvas, coco[t])


def openpose_frames(coco: np.ndarray, size: tuple[int, int]) -> Iterator[np.ndarray]:
    """COCO-18 keypoints ``(T, 18, 2)`` in pixels -> each frame drawn on black (BGR; one reused canvas)."""
    return pose_frames(coco, size, "openpose")
