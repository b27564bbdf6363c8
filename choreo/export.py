"""Dances out to the tools people use: OpenPose JSON, OpenPose pose images / video, CSV and JSON.

A dance here is what ``choreo generate`` writes: ``poses (T, 21, 2)`` float32 in model space (y up,
torso ~ 1, travel across the floor removed) at 30 fps, with the metadata ``<stem>.json`` beside the
``.npy``; a ``.motion.npz`` of ``choreo extract`` is read too (it has per-joint confidences, the
estimated-joint flags and the floor travel of its source).

Pixel space: the whole dance is fitted into ``size`` (width, height; default 512x768, portrait, as
pose-guided video generators expect) with ONE transform for every frame
(``px = x * scale + x0``, ``py = y0 - y * scale``; :func:`choreo.video.fit_frame`, the renderer's own
fit), so the dancer fills the frame without pulsing. Every export is one folder
``<out_dir>/<stem>-<format>/`` written into a temp folder and renamed at the end (complete or absent),
holding the files and ``export.json``: the dance's metadata, the size, the fps and the transform, so
the inverse (``x = (px - x0) / scale``, ``y = (y0 - py) / scale``) gives model space back.

Formats (:data:`FORMATS`):

* ``openpose-json``: ``<stem>_<12-digit frame>_keypoints.json`` per frame in OpenPose's schema
  (``version``, ``people[0].pose_keypoints_2d`` as x, y, confidence triples), BODY_25 or COCO-18
  (``layout``). The hands go in ``hand_{left,right}_keypoints_2d`` (21 triples, the middle-finger
  knuckle, OpenPose hand point 9, set; the others 0), which is what choreo's OpenPose reader takes as
  the hand. Points the layout has and choreo does not are derived (rules in :func:`openpose_keypoints`).
* ``pose-images`` / ``pose-video``: the OpenPose drawing of COCO-18 keypoints (:func:`draw_openpose`),
  a PNG per frame or an H.264 MP4.
* ``csv`` / ``json``: frame, time and pixel x, y (y down) of the 21 joints, with a header naming them.

Confidence written for a keypoint (openpose-json): a joint of the dance gets the dance's confidence
(``.motion.npz``; 1.0 for a generated dance); a joint the dance's flags mark as estimated gets at most
:data:`ESTIMATED_CONFIDENCE`; a point derived here (eyes, heels, big/small toes) gets
:data:`DERIVED_CONFIDENCE` times the smallest confidence of the joints it is made from; a missing (NaN)
joint is written ``0, 0, 0`` as OpenPose does.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator, Optional, Sequence, Union

import cv2
import numpy as np

from . import __version__, skeleton
from .errors import MotionError, OutputError

PathLike = Union[str, os.PathLike]
Progress = Optional[Callable[[int, int], None]]

FORMATS: tuple[str, ...] = ("openpose-json", "pose-images", "pose-video", "csv", "json")
OPENPOSE_LAYOUTS: tuple[str, ...] = ("body25", "coco18")
DEFAULT_SIZE: tuple[int, int] = (512, 768)
DEFAULT_MARGIN = 0.05  # fraction of the frame kept free on every side
EXPORT_FORMAT_VERSION = 1
PROVENANCE_NAME = "export.json"

ESTIMATED_CONFIDENCE = 0.5  # a joint the dance's flags mark as estimated (not measured)
DERIVED_CONFIDENCE = 0.5  # a point this module derives (eyes, heels, toes of BODY_25), times its sources'

# Rules for the points a layout has and choreo does not (in torso lengths or as fractions; 2D, y up).
EYE_TOWARDS_EAR = 0.45  # an eye sits this far from the nose towards its ear ...
EYE_ABOVE_NOSE = 0.06  # ... and this many torso lengths above the nose, along neck -> nose
TOE_HALF_SPREAD = 0.04  # big and small toe either side of choreo's toe, across the foot (their mean = the toe)
HEEL_SHIN = 0.12  # heel = ankle + 0.12 * (ankle - knee): just below the ankle in a front view

_J = skeleton.JOINT_INDEX
_HAND_POINTS = 21
_HAND_KNUCKLE = 9  # OpenPose hand model: 0 wrist, 1-4 thumb, 5-8 index, 9 middle-finger knuckle

# ---------------------------------------------------------------------------------- the OpenPose drawing
# The COCO-18 drawing scheme of the reference OpenPose renderer (CMU OpenPose, as re-implemented in
# Hzzone/pytorch-openpose and copied by ControlNet's annotator: lllyasviel/ControlNet-v1-1-nightly,
# annotator/openpose/util.py, draw_bodypose; the ComfyUI / controlnet_aux preprocessors draw the same):
# one colour per keypoint (RGB, keypoint i's dot has colour i), 17 limbs given as 1-based COCO-18 keypoint
# pairs (limb i is drawn in colour i), joint dots of radius 4 drawn first, then each limb as a filled
# ellipse of half-length |a - b| / 2 and half-width 4 px ("stickwidth"), blended 60 % over the canvas.
# Only the published constants are taken; the drawing below is choreo's own (and restricted to each
# limb's bounding box, which gives the same pixels as blending the whole frame).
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
OPENPOSE_LIMB_ALPHA = 0.6  # a limb is blended over the canvas at this weight


# ------------------------------------------------------------------------------------------ the dance


@dataclass
class DanceSource:
    """A dance to export: model-space poses and what is known about them."""

    poses: np.ndarray  # (T, 21, 2) float32 model space, y up
    fps: float = 30.0
    name: str = ""
    path: Optional[Path] = None
    metadata: Optional[dict] = None  # the .json beside a generated .npy (None when there is none)
    confidence: Optional[np.ndarray] = None  # (T, 21) when the source has it
    estimated: Optional[np.ndarray] = None  # (21,) bool flags when the source has them
    travel: Optional[np.ndarray] = None  # (T, 2) floor travel in torso lengths (from frame 0), if known
    notes: list = field(default_factory=list)


def _flags(value, where: str) -> np.ndarray:
    """Estimated-joint flags: 21 booleans, or a list of joint names."""
    if isinstance(value, list) and all(isinstance(v, str) for v in value):
        unknown = [v for v in value if v not in _J]
        if unknown:
            raise MotionError(f"{where}: unknown joint names in 'estimated': {', '.join(unknown)}")
        flags = np.zeros(skeleton.NUM_JOINTS, dtype=bool)
        flags[[_J[v] for v in value]] = True
        return flags
    flags = np.asarray(value)
    if flags.shape != (skeleton.NUM_JOINTS,):
        raise MotionError(f"{where}: 'estimated' must be 21 flags or a list of joint names")
    return flags.astype(bool)


def load_dance(path: PathLike) -> DanceSource:
    """A dance file -> :class:`DanceSource`; anything that is not a dance -> MotionError naming it.

    ``.npy`` ``(T, 21, 2)`` of ``choreo generate`` (model space) with its optional ``<stem>.json``
    (its ``fps``; optional ``estimated``: 21 flags or joint names; optional ``root_trajectory``
    ``(T, 2)``: floor travel in torso lengths); or a ``.motion.npz`` of ``choreo extract`` (its
    confidences, estimated flags and normalisation, from which the floor travel is restored).
    """
    from .io_utils import load_numpy

    path = Path(path)
    if not path.is_file():
        raise MotionError(f"{path}: no such dance file")
    name = path.name
    if name.endswith(".motion.npz"):
        try:
            with load_numpy(path, archive=True) as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError) as exc:
            raise MotionError(f"{path}: not a readable .motion.npz ({exc})") from None
        if "poses" not in data:
            raise MotionError(f"{path}: not a dance (a .motion.npz without 'poses')")
        poses = _check_dance(data["poses"], path)
        T = len(poses)
        conf = data.get("confidence")
        conf = np.asarray(conf, dtype=np.float32) if conf is not None and np.shape(conf) == (T, 21) else None
        est = data.get("estimated")
        est = np.asarray(est, dtype=bool) if est is not None and np.shape(est) == (21,) else None
        travel = None
        if "norm_root_trajectory" in data and "norm_scale" in data:
            root = np.asarray(data["norm_root_trajectory"], dtype=np.float64)
            scale = float(data["norm_scale"])
            if root.shape == (T, 2) and scale > 0:
                travel = ((root - root[0]) / scale).astype(np.float32)
        fps = float(data["fps"]) if "fps" in data else 30.0
        return DanceSource(poses, fps, name[: -len(".motion.npz")], path, None, conf, est, travel)
    if path.suffix.lower() != ".npy":
        raise MotionError(f"{path}: not a dance (expected a .npy of `choreo generate` or a .motion.npz)")
    try:
        array = load_numpy(path, archive=False)
    except (OSError, ValueError, EOFError) as exc:
        raise MotionError(f"{path}: not a dance: {exc}") from None
    poses = _check_dance(array, path)
    meta, est, travel, fps = None, None, None, 30.0
    sidecar = path.with_suffix(".json")
    if sidecar.is_file():
        try:
            meta = json.loads(sidecar.read_text())
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise MotionError(f"{sidecar}: the dance's metadata is not readable JSON ({exc})") from None
        if not isinstance(meta, dict):
            raise MotionError(f"{sidecar}: the dance's metadata is not a JSON object")
        fps = float(meta.get("fps", 30.0) or 30.0)
        if not (math.isfinite(fps) and fps > 0):
            raise MotionError(f"{sidecar}: invalid fps {meta.get('fps')!r}")
        if "estimated" in meta:
            est = _flags(meta["estimated"], str(sidecar))
        if "root_trajectory" in meta:
            travel = np.asarray(meta["root_trajectory"], dtype=np.float32)
            if travel.shape != (len(poses), 2):
                raise MotionError(f"{sidecar}: 'root_trajectory' must be ({len(poses)}, 2), got {travel.shape}")
    return DanceSource(poses, fps, path.stem, path, meta, None, est, travel)


def _check_dance(array, path: Path) -> np.ndarray:
    a = np.asarray(array)
    if not np.issubdtype(a.dtype, np.number) or a.ndim != 3 or a.shape[1:] != (skeleton.NUM_JOINTS, 2):
        raise MotionError(
            f"{path}: not a dance: array of shape {a.shape} and type {a.dtype}, expected (frames, 21, 2) numbers"
        )
    if len(a) == 0:
        raise MotionError(f"{path}: the dance has no frames")
    a = a.astype(np.float32)
    if not np.isfinite(a).any():
        raise MotionError(f"{path}: every joint of the dance is NaN")
    return a


# -------------------------------------------------------------------------------------- pixel space


@dataclass
class Transform:
    """Model space (y up) -> pixels (y down): ``px = x * scale + x0``, ``py = y0 - y * scale``."""

    scale: float
    x0: float
    y0: float

    def to_pixels(self, poses: np.ndarray) -> np.ndarray:
        p = np.asarray(poses, dtype=np.float64)
        return np.stack([p[..., 0] * self.scale + self.x0, self.y0 - p[..., 1] * self.scale], axis=-1)

    def to_model(self, pixels: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`to_pixels`."""
        q = np.asarray(pixels, dtype=np.float64)
        return np.stack([(q[..., 0] - self.x0) / self.scale, (self.y0 - q[..., 1]) / self.scale], axis=-1)

    def to_dict(self) -> dict:
        return {
            "scale": self.scale,
            "x0": self.x0,
            "y0": self.y0,
            "pixels_from_model": "px = x * scale + x0; py = y0 - y * scale (model space: y up, torso ~ 1)",
            "model_from_pixels": "x = (px - x0) / scale; y = (y0 - py) / scale",
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Transform":
        return cls(float(d["scale"]), float(d["x0"]), float(d["y0"]))


def parse_size(text: Union[str, Sequence[int]]) -> tuple[int, int]:
    """'512x768' (or a (w, h) pair) -> (w, h): even numbers from 16 to 7680x4320, else OutputError."""
    from .video import check_size

    if isinstance(text, str):
        parts = text.lower().replace("*", "x").split("x")
        if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
            raise OutputError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 512x768")
        text = (int(parts[0]), int(parts[1]))
    return check_size(text)


def fit_transform(poses: np.ndarray, size: tuple[int, int], margin: float = DEFAULT_MARGIN) -> Transform:
    """One transform for the whole dance that fits every frame (and the head) into ``size``."""
    from .video import fit_frame

    if not (0 <= margin < 0.5):
        raise OutputError(f"--margin must be from 0 to 0.5 (a fraction of the frame), got {margin}")
    f = fit_frame(poses, size, margin=margin)
    return Transform(f.scale, f.x0, f.y0)


# --------------------------------------------------------------------------------- keypoint layouts


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 1e-12, v / np.where(n > 1e-12, n, 1.0), 0.0)


def joint_confidence(dance: DanceSource, n_frames: Optional[int] = None) -> np.ndarray:
    """Per-frame confidence of the 21 joints: the source's, capped at ESTIMATED_CONFIDENCE where the
    flags say estimated; 1.0 for a generated dance; 0 where a joint is NaN."""
    T = len(dance.poses) if n_frames is None else n_frames
    conf = np.ones((T, skeleton.NUM_JOINTS), dtype=np.float64)
    if dance.confidence is not None and len(dance.confidence) == T:
        conf = np.clip(np.asarray(dance.confidence, dtype=np.float64), 0.0, 1.0)
    if dance.estimated is not None:
        conf[:, dance.estimated] = np.minimum(conf[:, dance.estimated], ESTIMATED_CONFIDENCE)
    return conf


def openpose_keypoints(
    poses: np.ndarray, conf: np.ndarray, layout: str
) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """21-joint poses ``(T, 21, 2)`` (any units, y up) and confidences ``(T, 21)`` -> the keypoints of an
    OpenPose layout ``(T, K, 2)``, their confidences ``(T, K)`` and names.

    Points choreo does not have (rules in 2D, y up; T = torso length of the frame):
      * REye/LEye = Nose + 0.45 (Ear - Nose) + 0.06 T along Neck -> Nose;
      * BODY_25 R/LBigToe and R/LSmallToe = Toe -+ 0.04 T across the foot (Ankle -> Toe), the big toe on
        the body's side, so their mean is choreo's toe exactly (what the reader takes back);
      * BODY_25 R/LHeel = Ankle + 0.12 (Ankle - Knee).
    Their confidence is DERIVED_CONFIDENCE x the smallest of their sources'. NaN points get confidence 0.
    """
    if layout not in OPENPOSE_LAYOUTS:
        raise OutputError(f"unknown OpenPose layout {layout!r} (choose {', '.join(OPENPOSE_LAYOUTS)})")
    names = skeleton.LAYOUTS[layout]
    p = np.asarray(poses, dtype=np.float64)
    c = np.where(np.isfinite(p).all(-1), conf, 0.0)
    T = len(p)
    pts = {n: (p[:, _J[n]], c[:, _J[n]]) for n in skeleton.JOINTS}
    torso = np.linalg.norm(p[:, _J["Neck"]] - p[:, _J["MidHip"]], axis=-1)[:, None]
    nose, cn = pts["Nose"]
    up = _unit(nose - p[:, _J["Neck"]])
    for side in "RL":
        ear, ce = pts[side + "Ear"]
        pts[side + "Eye"] = (nose + EYE_TOWARDS_EAR * (ear - nose) + EYE_ABOVE_NOSE * torso * up,
                             DERIVED_CONFIDENCE * np.minimum(cn, ce))  # fmt: skip
    if layout == "body25":
        mid_x = p[:, _J["MidHip"], 0]
        for side in "RL":
            toe, ct = pts[side + "Toe"]
            ankle, ca = pts[side + "Ankle"]
            knee, ck = pts[side + "Knee"]
            f = _unit(toe - ankle)
            across = np.stack([-f[:, 1], f[:, 0]], axis=-1)
            inward = np.where(((mid_x - toe[:, 0]) * across[:, 0] >= 0)[:, None], across, -across)
            off = TOE_HALF_SPREAD * torso * inward
            foot_c = DERIVED_CONFIDENCE * np.minimum(ct, ca)
            pts[side + "BigToe"] = (toe + off, foot_c)
            pts[side + "SmallToe"] = (toe - off, foot_c)
            pts[side + "Heel"] = (ankle + HEEL_SHIN * (ankle - knee), DERIVED_CONFIDENCE * np.minimum(ca, ck))
    kp = np.stack([pts[n][0] for n in names], axis=1)
    kc = np.stack([pts[n][1] for n in names], axis=1)
    ok = np.isfinite(kp).all(-1) & (kc > 0)
    kc = np.where(ok, kc, 0.0)
    kp = np.where(ok[..., None], kp, np.nan)
    assert kp.shape == (T, len(names), 2)
    return kp, kc, names


# ----------------------------------------------------------------------------------------- drawing


_COLORS_BGR = [tuple(int(v) for v in c[::-1]) for c in OPENPOSE_COLORS]


def draw_openpose(canvas: np.ndarray, keypoints: np.ndarray, bgr: bool = True) -> np.ndarray:
    """Draw COCO-18 ``keypoints (18, 2)`` (pixels, y down; NaN = missing) on ``canvas (H, W, 3)`` uint8 in
    place, with the reference OpenPose scheme (see :data:`OPENPOSE_COLORS`); returns the canvas.

    ``bgr``: the canvas is BGR (OpenCV's order; PNG and video writers); else RGB. As the reference,
    coordinates are truncated to whole pixels, the dots go first and each limb is blended over them.
    """
    colors = _COLORS_BGR if bgr else OPENPOSE_COLORS
    kp = np.asarray(keypoints, dtype=np.float64)
    ok = np.isfinite(kp).all(-1)
    H, W = canvas.shape[:2]
    ipts = np.where(ok[:, None], kp, 0.0).astype(np.int64)
    for i in range(18):
        if ok[i]:
            cv2.circle(canvas, (int(ipts[i, 0]), int(ipts[i, 1])), OPENPOSE_JOINT_RADIUS, colors[i], thickness=-1)
    for i, (a, b) in enumerate(OPENPOSE_LIMBS):
        if not (ok[a] and ok[b]):
            continue
        (xa, ya), (xb, yb) = kp[a], kp[b]
        length = math.hypot(xa - xb, ya - yb)
        angle = math.degrees(math.atan2(ya - yb, xa - xb))
        centre = (int((xa + xb) / 2), int((ya + yb) / 2))
        poly = cv2.ellipse2Poly(centre, (int(length / 2), OPENPOSE_STICK_WIDTH), int(angle), 0, 360, 1)
        bx, by, bw, bh = cv2.boundingRect(poly)
        x_lo, y_lo, x_hi, y_hi = max(bx, 0), max(by, 0), min(bx + bw, W), min(by + bh, H)
        if x_lo >= x_hi or y_lo >= y_hi:
            continue
        roi = canvas[y_lo:y_hi, x_lo:x_hi]
        layer = roi.copy()
        poly -= np.array([x_lo, y_lo], dtype=poly.dtype)
        cv2.fillConvexPoly(layer, poly, colors[i])
        cv2.addWeighted(roi, 1.0 - OPENPOSE_LIMB_ALPHA, layer, OPENPOSE_LIMB_ALPHA, 0, dst=roi)
    return canvas


# --------------------------------------------------------------------------------- atomic folders


def export_folder(out_dir: PathLike, name: str, fmt: str) -> Path:
    """``<out_dir>/<name>-<format>``: the folder one export writes."""
    return Path(out_dir) / f"{name}-{fmt}"


def check_folder_writable(folder: PathLike, force: bool = False) -> Path:
    """Refuse an existing output folder unless ``force``; make sure it can be created where it goes."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{folder}: exists and is not a folder; choose another -o")
    if folder.exists() and not force:
        raise OutputError(f"{folder}: already exists (use --force to replace it, or choose another -o)")
    existing = folder.parent
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{existing}: is not a folder, so {folder} cannot be written there")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"{folder.parent}: output folder is not writable")
    return folder


@contextlib.contextmanager
def atomic_folder(folder: PathLike, force: bool = False) -> Iterator[Path]:
    """Yield a temp folder beside ``folder``; on success it is renamed onto ``folder`` (an old one is
    replaced only with ``force``). A failure or interruption leaves neither the folder nor the temp."""
    folder = check_folder_writable(folder, force)
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".part", dir=folder.parent))
    except OSError as exc:
        raise OutputError(f"{folder.parent}: cannot create the output folder ({exc.strerror or exc})") from None
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        old = None
        if folder.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".old", dir=folder.parent))
            os.rmdir(old)
            os.replace(folder, old)
        os.replace(tmp, folder)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# ----------------------------------------------------------------------------------------- export


@dataclass
class ExportResult:
    folder: Path
    files: int
    frames: int
    transform: Transform
    notes: list


def _frame_name(stem: str, t: int, ext: str) -> str:
    return f"{stem}_{t:012d}{ext}"


def _r(v: float) -> float:
    return round(float(v), 3)


def _triples(kp: np.ndarray, kc: np.ndarray) -> list:
    flat = []
    for (x, y), c in zip(kp, kc):
        flat += [_r(x), _r(y), round(float(c), 4)] if c > 0 else [0, 0, 0]
    return flat


def _write_openpose(tmp: Path, stem: str, pixels: np.ndarray, conf: np.ndarray, layout: str, progress: Progress) -> int:
    kp, kc, _ = openpose_keypoints(pixels, conf, layout)
    hands = {}
    for side, key in (("R", "hand_right_keypoints_2d"), ("L", "hand_left_keypoints_2d")):
        j = _J[side + "Hand"]
        hands[key] = (pixels[:, j], np.where(np.isfinite(pixels[:, j]).all(-1), conf[:, j], 0.0))
    T = len(kp)
    for t in range(T):
        person = {"person_id": [-1], "pose_keypoints_2d": _triples(kp[t], kc[t]), "face_keypoints_2d": []}
        for key in ("hand_left_keypoints_2d", "hand_right_keypoints_2d"):
            hp, hc = hands[key]
            flat = [0] * (3 * _HAND_POINTS)
            if hc[t] > 0:
                flat[3 * _HAND_KNUCKLE : 3 * _HAND_KNUCKLE + 3] = [_r(hp[t, 0]), _r(hp[t, 1]), round(float(hc[t]), 4)]
            person[key] = flat
        for key in ("pose_keypoints_3d", "face_keypoints_3d", "hand_left_keypoints_3d", "hand_right_keypoints_3d"):
            person[key] = []
        doc = {"version": 1.3, "people": [person]}
        (tmp / _frame_name(stem, t, "_keypoints.json")).write_text(json.dumps(doc, separators=(",", ":")))
        if progress and (t % 100 == 99 or t == T - 1):
            progress(t + 1, T)
    return T


def _frames_bgr(coco: np.ndarray, size: tuple[int, int]) -> Iterator[np.ndarray]:
    w, h = size
    canvas = np.zeros((h, w, 3), dtype=np.uint8)
    for t in range(len(coco)):
        canvas[:] = 0
        yield draw_openpose(canvas, coco[t])


def _write_images(
    tmp: Path, stem: str, coco: np.ndarray, size: tuple[int, int], progress: Progress, threads: int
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
        (tmp / _frame_name(stem, t, ".png")).write_bytes(data.tobytes())

    if threads <= 1:
        for t, frame in enumerate(_frames_bgr(coco, size)):
            encode((t, frame))
            if progress and (t % 100 == 99 or t == T - 1):
                progress(t + 1, T)
        return T
    with ThreadPoolExecutor(threads) as pool:  # OpenCV's PNG encoder and file writes release the GIL
        pending = []
        for t, frame in enumerate(_frames_bgr(coco, size)):
            pending.append(pool.submit(encode, (t, frame.copy())))
            if len(pending) >= 4 * threads:
                pending.pop(0).result()
            if progress and (t % 100 == 99 or t == T - 1):
                progress(t + 1, T)
        for f in pending:
            f.result()
    return T


def _write_video(
    path: Path, coco: np.ndarray, size: tuple[int, int], fps: float, progress: Progress, preset: str
) -> int:
    from .video import encode_h264

    return encode_h264(_frames_bgr(coco, size), path, size, fps, len(coco), preset=preset, crf=18,
                       progress=progress, progress_every=100, name=path.name)


def _cell(v: float) -> str:
    return "" if not math.isfinite(v) else f"{v:.3f}"


def _write_table(tmp: Path, stem: str, fmt: str, pixels: np.ndarray, fps: float, size: tuple[int, int]) -> int:
    T = len(pixels)
    times = np.arange(T) / fps
    if fmt == "csv":
        header = ["frame", "time"] + [f"{n}_{axis}" for n in skeleton.JOINTS for axis in ("x", "y")]
        lines = [",".join(header)]
        flat = pixels.reshape(T, -1)
        for t in range(T):
            lines.append(f"{t},{times[t]:.6f}," + ",".join(_cell(v) for v in flat[t]))
        (tmp / f"{stem}.csv").write_text("\n".join(lines) + "\n")
    else:
        frames = [
            {"frame": t, "time": round(float(times[t]), 6),
             "keypoints": [[_r(x), _r(y)] if math.isfinite(x) and math.isfinite(y) else None for x, y in pixels[t]]}
            for t in range(T)
        ]  # fmt: skip
        doc = {"joints": list(skeleton.JOINTS), "fps": fps, "width": size[0], "height": size[1],
               "units": "pixels, x right, y down", "frames": frames}  # fmt: skip
        (tmp / f"{stem}.json").write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    return 1


def export_dance(
    dance: Union[PathLike, DanceSource],
    fmt: str,
    out_dir: PathLike = ".",
    size: Union[str, Sequence[int]] = DEFAULT_SIZE,
    margin: float = DEFAULT_MARGIN,
    layout: str = "body25",
    fps: Optional[float] = None,
    travel: bool = False,
    force: bool = False,
    progress: Progress = None,
    threads: int = 2,
    preset: str = "ultrafast",
) -> ExportResult:
    """Export one dance (a path, see :func:`load_dance`, or a :class:`DanceSource`) to
    ``<out_dir>/<stem>-<fmt>/`` (complete or absent) with ``export.json`` beside the files.

    ``fmt``: one of :data:`FORMATS`. ``size`` (w, h) or 'WxH'; ``margin`` a fraction of the frame;
    ``layout`` body25 or coco18 (openpose-json); ``fps`` resamples (default: the dance's own);
    ``travel`` adds the source's floor travel back (a note says so when the source has none).
    ``threads``: PNG encoders at once (pose-images); ``preset``: the x264 preset of pose-video
    (ultrafast: a stick figure on black stays small, and a 3-minute dance encodes in seconds).
    """
    if fmt not in FORMATS:
        raise OutputError(f"unknown export format {fmt!r} (choose {', '.join(FORMATS)})")
    if layout not in OPENPOSE_LAYOUTS:
        raise OutputError(f"unknown layout {layout!r} (choose {', '.join(OPENPOSE_LAYOUTS)})")
    w, h = parse_size(size)
    if fps is not None and not (math.isfinite(fps) and 1 <= fps <= 240):
        raise OutputError(f"--fps must be between 1 and 240, got {fps}")
    src = dance if isinstance(dance, DanceSource) else load_dance(dance)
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
            confidence={"joint": "the dance's (1.0 for a generated dance)", "estimated_joint": ESTIMATED_CONFIDENCE,
                        "derived_point_factor": DERIVED_CONFIDENCE, "missing": 0.0},  # fmt: skip
        )
    if fmt in ("pose-images", "pose-video"):
        provenance["drawing"] = "OpenPose COCO-18 scheme (limb colours, 4 px dots, 4 px sticks, 60 % blend)"
    with atomic_folder(folder, force) as tmp:
        if fmt == "openpose-json":
            files = _write_openpose(tmp, stem, pixels, conf, layout, progress)
        elif fmt in ("pose-images", "pose-video"):
            coco, _, _ = openpose_keypoints(pixels, conf, "coco18")
            if fmt == "pose-images":
                files = _write_images(tmp, stem, coco, (w, h), progress, threads)
            else:
                files = _write_video(tmp / f"{stem}.mp4", coco, (w, h), out_fps, progress, preset)
        else:
            files = _write_table(tmp, stem, fmt, pixels, out_fps, (w, h))
        provenance["files"] = files
        (tmp / PROVENANCE_NAME).write_text(json.dumps(provenance, indent=2) + "\n")
    return ExportResult(folder, files, int(len(poses)), transform, notes)


def read_provenance(folder: PathLike) -> dict:
    """The ``export.json`` of an export folder (OutputError if it has none)."""
    path = Path(folder) / PROVENANCE_NAME
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise OutputError(f"{path}: not a readable export record ({exc})") from None


def to_model_space(pixels: np.ndarray, provenance: dict) -> np.ndarray:
    """Pixel coordinates (y down) of an export -> model space, with the transform its export.json records."""
    return Transform.from_dict(provenance["transform"]).to_model(pixels)
