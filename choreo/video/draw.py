"""Stick figures: the fit of a whole dance into a frame, one frame drawn, and a video's frames drawn fast.

Poses are ``(T, 21, 2)`` y-up in any units (model space, metres or pixels): the whole clip is fitted
into the frame with one scale for all frames, so the figure does not pulse. Frames are drawn with
OpenCV; :func:`_video_frames` gives a video's frames as I420, redrawing only the box around the figure.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping, Optional, Sequence, Union

import cv2
import numpy as np

from .. import skeleton
from ..errors import MotionError, OutputError

RGB = tuple[int, int, int]
PathLike = Union[str, os.PathLike]
Progress = Optional[Callable[[int, int], None]]

# Colours are RGB. Left limbs orange, right limbs blue, centre (spine, neck, head) light grey.
DEFAULT_COLORS: dict[str, RGB] = {"left": (255, 140, 30), "right": (40, 150, 255), "center": (235, 235, 235)}
DEFAULT_BACKGROUND: RGB = (16, 16, 24)
HEAD_RADIUS = 0.22  # head circle radius, in torso lengths
MARGIN = 0.06  # fraction of the frame kept free on every side
_SHIFT = 4  # OpenCV fixed-point bits: sub-pixel positions, so slow motion does not jitter
_NAMED = {
    "black": (0, 0, 0), "white": (255, 255, 255), "red": (230, 40, 40), "green": (40, 200, 60),
    "blue": (40, 110, 255), "orange": (255, 140, 30), "yellow": (250, 220, 40), "cyan": (40, 220, 230),
    "magenta": (230, 60, 220), "grey": (128, 128, 128), "gray": (128, 128, 128), "navy": (16, 16, 60),
}  # fmt: skip


def parse_color(text: Union[str, Sequence[int]]) -> RGB:
    """'#ff8800', 'ff8800', '255,136,0' or a colour name (or an (r, g, b) tuple) -> (r, g, b)."""
    if not isinstance(text, str):
        rgb = tuple(int(v) for v in text)
        if len(rgb) != 3 or not all(0 <= v <= 255 for v in rgb):
            raise OutputError(f"colour must be 3 values 0-255, got {text!r}")
        return rgb  # type: ignore[return-value]
    t = text.strip().lower()
    if t in _NAMED:
        return _NAMED[t]
    if re.fullmatch(r"#?[0-9a-f]{6}", t):
        t = t.lstrip("#")
        return (int(t[0:2], 16), int(t[2:4], 16), int(t[4:6], 16))
    parts = [p for p in re.split(r"[,\s]+", t) if p]
    if len(parts) == 3 and all(p.isdigit() and int(p) <= 255 for p in parts):
        return (int(parts[0]), int(parts[1]), int(parts[2]))
    raise OutputError(f"unknown colour {text!r} (use #rrggbb, r,g,b or one of {', '.join(sorted(_NAMED))})")


def _colors(colors) -> dict[str, RGB]:
    if colors is None:
        return dict(DEFAULT_COLORS)
    if isinstance(colors, Mapping):
        out = dict(DEFAULT_COLORS)
        for key, value in colors.items():
            if key not in out:
                raise OutputError(f"unknown colour role {key!r} (left, right, center)")
            out[key] = parse_color(value)
        return out
    values = list(colors)
    if len(values) != 3:
        raise OutputError(f"colors: give three colours (left, right, centre), got {len(values)}")
    return dict(zip(("left", "right", "center"), (parse_color(v) for v in values)))


def _bgr(rgb: RGB) -> tuple[int, int, int]:
    return (int(rgb[2]), int(rgb[1]), int(rgb[0]))


def _check_poses(poses) -> np.ndarray:
    p = np.asarray(poses, dtype=np.float64)
    if p.ndim != 3 or p.shape[1:] != (skeleton.NUM_JOINTS, 2):
        raise MotionError(f"a dance to render must have shape (T, 21, 2), got {p.shape}")
    if len(p) == 0:
        raise MotionError("the dance has no frames")
    if not np.isfinite(p).any():
        raise MotionError("every joint of the dance is NaN or infinite: nothing to draw")
    return p


def check_size(size) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError):
        raise OutputError(f"size must be (width, height), got {size!r}") from None
    if w < 16 or h < 16 or w % 2 or h % 2 or w > 7680 or h > 4320:
        raise OutputError(f"size {w}x{h}: width and height must be even numbers from 16 to 7680x4320")
    return w, h


CAMERAS = ("auto", "follow", "fixed")
DEAD_ZONE = 0.75  # torso lengths the hips may stray from the auto camera's centre before it pans


def _camera_mode(follow) -> str:
    """``follow``: True / "follow", False / "fixed", or "auto" -> one of :data:`CAMERAS`."""
    if follow is True or follow == "follow":
        return "follow"
    if follow is False or follow is None or follow == "fixed":
        return "fixed"
    if follow == "auto":
        return "auto"
    raise OutputError(f"camera must be one of {', '.join(CAMERAS)}, got {follow!r}")


def pan_camera(poses: np.ndarray, fps: float, dead_zone: float = DEAD_ZONE) -> np.ndarray:
    """The camera's x (T,) that keeps a travelling dancer in view: it holds still while the 1-s average of
    the hips (the root :func:`choreo.skeleton.normalize` takes out, the "follow" camera's centre) stays
    within ``dead_zone`` torso lengths of its centre, pans when they leave it, and eases every pan over
    a second (a camera operator's lazy follow, not a lock on the hips)."""
    from scipy.ndimage import gaussian_filter1d

    p = np.asarray(poses, np.float64)
    torso = skeleton.torso_length(p)
    camera = np.zeros(len(p))
    if not np.isfinite(torso) or torso <= 0 or not np.isfinite(p[:, skeleton.JOINT_INDEX["MidHip"]]).any():
        return camera
    hip = np.asarray(skeleton.normalize(p, fps=fps)[1].root_trajectory, np.float64)[:, 0]
    zone = dead_zone * torso
    centre = hip[0]
    for t, x in enumerate(hip):
        centre = min(max(centre, x - zone), x + zone)
        camera[t] = centre
    if np.ptp(camera) == 0:
        return camera
    return gaussian_filter1d(camera, 0.5 * fps, mode="nearest", truncate=3.0)


def _following(poses: np.ndarray, fps: float, follow) -> np.ndarray:
    """The dance as the camera sees it. ``follow``: "follow" (True) the dance relative to its 1-second hip
    average (model space); "fixed" (False) unchanged; "auto" the lazy pan of :func:`pan_camera`, and
    unchanged when the dancer never leaves its dead zone."""
    mode = _camera_mode(follow)
    if mode == "fixed":
        return poses
    if mode == "follow":
        return skeleton.normalize(poses, fps=fps)[0].astype(np.float64)
    camera = pan_camera(poses, fps)
    if np.ptp(camera) == 0:
        return poses
    out = np.array(poses, np.float64)
    out[..., 0] -= camera[:, None]
    return out


def pixels_from_model(poses: np.ndarray, scale: float, x0: float, y0: float) -> np.ndarray:
    """Points ``(..., 2)`` y up -> pixels, y down: ``px = x * scale + x0``, ``py = y0 - y * scale`` (float64)."""
    p = np.asarray(poses, dtype=np.float64)
    return np.stack([p[..., 0] * scale + x0, y0 - p[..., 1] * scale], axis=-1)


@dataclass
class Frame:
    """How dance coordinates map to pixels of one canvas: ``px = x * scale + x0``, ``py = y0 - y * scale``."""

    scale: float
    x0: float
    y0: float
    head_radius_px: float

    def to_pixels(self, poses: np.ndarray) -> np.ndarray:
        """``(..., 21, 2)`` y-up -> pixel coordinates ``(..., 21, 2)`` float, y down."""
        return pixels_from_model(poses, self.scale, self.x0, self.y0)


def fit_frame(poses: np.ndarray, size: tuple[int, int], margin: float = MARGIN) -> Frame:
    """One scale and offset that fit every frame of ``poses (T, 21, 2)`` (and the head) into ``size``."""
    p = _check_poses(poses)
    w, h = size
    torso = skeleton.torso_length(p)
    xy = p.reshape(-1, 2)
    xy = xy[np.isfinite(xy).all(-1)]
    lo, hi = xy.min(0), xy.max(0)
    extent = hi - lo
    if not np.isfinite(torso) or torso <= 0:
        torso = max(float(extent.max()) / 4, 1e-6)
    r = HEAD_RADIUS * torso
    lo, hi = lo - r, hi + r  # the head circle and the line caps stay inside too
    extent = np.maximum(hi - lo, 1e-9)
    scale = min(w * (1 - 2 * margin) / extent[0], h * (1 - 2 * margin) / extent[1])
    cx, cy = (lo + hi) / 2
    return Frame(scale=float(scale), x0=w / 2 - cx * scale, y0=h / 2 + cy * scale, head_radius_px=float(r * scale))


_J = skeleton.JOINT_INDEX
_HEAD = [_J["Nose"], _J["REar"], _J["LEar"]]


def _bone_roles() -> list[str]:
    roles = []
    for _, child in skeleton.BONES:
        roles.append("left" if child in skeleton.LEFT else "right" if child in skeleton.RIGHT else "center")
    return roles


_ROLES = _bone_roles()
# Draw the centre first, then the right side, then the left (so both sides stay visible where they cross).
_ORDER = sorted(range(len(skeleton.BONES)), key=lambda b: {"center": 0, "right": 1, "left": 2}[_ROLES[b]])


def draw_frame(
    canvas: np.ndarray,
    points: np.ndarray,
    colors=None,
    line_width: int = 3,
    head_radius: Optional[float] = None,
    joint_dots: bool = True,
) -> np.ndarray:
    """Draw one stick figure in place on ``canvas (H, W, 3)`` uint8 BGR and return it.

    ``points (21, 2)``: pixel coordinates (y down, see :meth:`Frame.to_pixels`); NaN joints are skipped
    with their bones. Left limbs, right limbs and the centre (neck, spine, head) get the three
    ``colors`` (RGB; a mapping with left/right/center, or a 3-sequence); the head is a circle of
    ``head_radius`` pixels (default: from the neck-hip length) around the mean of nose and ears.
    """
    rgb = _colors(colors)
    bgr = {role: _bgr(c) for role, c in rgb.items()}
    pts = np.asarray(points, dtype=np.float64)
    ok = np.isfinite(pts).all(-1)
    fixed = np.round(np.nan_to_num(pts) * (1 << _SHIFT)).astype(np.int64)
    head = [j for j in _HEAD if ok[j]]
    centre = None
    if head:
        if head_radius is None:
            neck, hip = _J["Neck"], _J["MidHip"]
            torso = float(np.linalg.norm(pts[neck] - pts[hip])) if ok[neck] and ok[hip] else 0.0
            head_radius = HEAD_RADIUS * torso
        if head_radius > 1:
            centre = tuple(map(int, np.round(pts[head].mean(0) * (1 << _SHIFT)).astype(np.int64)))
    _draw_fixed(canvas, fixed.tolist(), ok.tolist(), centre, _head_fixed(head_radius), _bone_styles(bgr),
                max(1, int(line_width)), joint_dots)
    return canvas


def _head_fixed(head_radius: Optional[float]) -> int:
    return int(round(head_radius * (1 << _SHIFT))) if head_radius else 0


def _bone_styles(bgr: Mapping[str, tuple[int, int, int]]) -> tuple[list, list, tuple[int, int, int]]:
    """(bones in drawing order as (a, b, colour), joints as (j, colour), head colour) for :func:`_draw_fixed`."""
    bones = [(*skeleton.BONES[b], bgr[_ROLES[b]]) for b in _ORDER]
    joints = [(j, bgr["left" if j in skeleton.LEFT else "right" if j in skeleton.RIGHT else "center"])
              for j in range(skeleton.NUM_JOINTS)]  # fmt: skip
    return bones, joints, bgr["center"]


def _draw_fixed(canvas, fixed: list, ok: list, centre, head_fixed: int, styles, lw: int, joint_dots: bool = True) -> None:
    """The OpenCV calls of :func:`draw_frame`, on joints already in fixed point (lists of ints):
    bones, then joint dots, then the head circle (when ``centre`` is not None)."""
    bones, joints, head_colour = styles
    line, circle, aa = cv2.line, cv2.circle, cv2.LINE_AA
    for a, c, colour in bones:
        if ok[a] and ok[c]:
            line(canvas, fixed[a], fixed[c], colour, lw, aa, _SHIFT)
    if joint_dots:
        dot = max(1, int(round(lw * 0.9))) << _SHIFT
        for j, colour in joints:
            if ok[j]:
                circle(canvas, fixed[j], dot, colour, -1, aa, _SHIFT)
    if centre is not None:
        circle(canvas, centre, head_fixed, head_colour, lw, aa, _SHIFT)


def default_line_width(size: tuple[int, int]) -> int:
    """3 px at 480 lines high, scaled with the frame height."""
    return max(2, int(round(size[1] / 160)))


def render_frame(
    poses: np.ndarray,
    index: int,
    size: tuple[int, int] = (640, 480),
    colors=None,
    background: Union[str, RGB] = DEFAULT_BACKGROUND,
    line_width: Optional[int] = None,
) -> np.ndarray:
    """Frame ``index`` of a dance, fitted like the whole video would be -> ``(H, W, 3)`` uint8 RGB."""
    p = _check_poses(poses)
    w, h = check_size(size)
    fit = fit_frame(p, (w, h))
    canvas = np.empty((h, w, 3), dtype=np.uint8)
    canvas[:] = _bgr(parse_color(background))
    draw_frame(canvas, fit.to_pixels(p[index]), colors, line_width or default_line_width((w, h)), fit.head_radius_px)
    return canvas[..., ::-1].copy()


def _video_frames(
    pixels: np.ndarray, size: tuple[int, int], rgb: Mapping[str, RGB], background: RGB, lw: int, head_radius: float
) -> Iterable[np.ndarray]:
    """The I420 frames of :func:`draw_frame` for each of ``pixels (T, 21, 2)`` on a plain background, drawn
    incrementally: each frame only clears, redraws and converts the box around the figure now and in the
    previous frame (the rest of a stick-figure frame is background). The same bytes as a full redraw and
    conversion of every frame (tested), at a fraction of the cost. Yields one reused buffer."""
    w, h = size
    bgr = {role: _bgr(c) for role, c in rgb.items()}
    styles = _bone_styles(bgr)
    bg = _bgr(background)
    ok = np.isfinite(pixels).all(-1)  # (T, 21)
    fixed = np.round(np.nan_to_num(pixels) * (1 << _SHIFT)).astype(np.int64)
    head_ok = ok[:, _HEAD]
    n_head = head_ok.sum(1)
    head_sum = np.where(head_ok[..., None], pixels[:, _HEAD], 0.0).sum(1)  # the mean of draw_frame, per frame
    with np.errstate(invalid="ignore", divide="ignore"):
        centres = np.round(head_sum / np.maximum(n_head, 1)[:, None] * (1 << _SHIFT)).astype(np.int64)
    draw_head = (n_head > 0) & (head_radius > 1)
    head_fixed = _head_fixed(head_radius)
    # The box each figure is drawn in: its joints and head circle, plus the line width and anti-aliasing.
    pad = lw + max(1, int(round(lw * 0.9))) + 4
    lo = np.where(ok[..., None], pixels, np.inf).min(axis=1) - pad  # (T, 2); inf when no joint is drawn
    hi = np.where(ok[..., None], pixels, -np.inf).max(axis=1) + pad
    r = head_radius + lw + 4
    centre_px = head_sum / np.maximum(n_head, 1)[:, None]
    lo = np.where(draw_head[:, None], np.minimum(lo, centre_px - r), lo)
    hi = np.where(draw_head[:, None], np.maximum(hi, centre_px + r), hi)
    empty = ~ok.any(1)[:, None]
    lo = np.where(empty, 0.0, np.clip(lo, 0, [w, h]))
    hi = np.where(empty, 0.0, np.clip(hi, 0, [w, h]))
    boxes = np.concatenate([np.floor(lo / 2) * 2, np.ceil(hi / 2) * 2], axis=1).astype(np.int64)  # x0 y0 x1 y1, even
    boxes[:, 2:] = np.maximum(boxes[:, 2:], boxes[:, :2])

    canvas = np.empty((h, w, 3), dtype=np.uint8)
    canvas[:] = bg
    frame = cv2.cvtColor(canvas, cv2.COLOR_BGR2YUV_I420).reshape(-1)
    y_plane = frame[: w * h].reshape(h, w)
    u_plane, v_plane = frame[w * h :].reshape(2, h // 2, w // 2)
    fixed_list, ok_list, centres_list, draw_list = fixed.tolist(), ok.tolist(), centres.tolist(), draw_head.tolist()
    previous = (0, 0, 0, 0)
    for t, box in enumerate(boxes.tolist()):
        x0, y0 = min(box[0], previous[0]), min(box[1], previous[1])
        x1, y1 = max(box[2], previous[2]), max(box[3], previous[3])
        if box[2] == box[0]:  # nothing to draw now: clear the previous figure
            x0, y0, x1, y1 = previous
        elif previous[2] == previous[0]:
            x0, y0, x1, y1 = box
        previous = box
        if x1 > x0 and y1 > y0:
            cv2.rectangle(canvas, (x0, y0), (x1 - 1, y1 - 1), bg, -1)
            _draw_fixed(canvas, fixed_list[t], ok_list[t], centres_list[t] if draw_list[t] else None, head_fixed, styles, lw)
            yuv = cv2.cvtColor(canvas[y0:y1, x0:x1], cv2.COLOR_BGR2YUV_I420)
            rw, rh = x1 - x0, y1 - y0
            y_plane[y0:y1, x0:x1] = yuv[:rh]
            chroma = yuv[rh:].reshape(2, rh // 2, rw // 2)
            u_plane[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2] = chroma[0]
            v_plane[y0 // 2 : y1 // 2, x0 // 2 : x1 // 2] = chroma[1]
        yield frame
