"""Read coach dances from the formats people's tools write, as 21-joint :class:`Motion` clips at 30 fps.

Formats (picked from the path, see :func:`read_motion`):

* the data pack's ``.npz`` clips (``keypoints``, ``joint_names``, ``confidence``, ``fps``; 2D pixels y down
  or 3D metres y up), and the ``.motion.npz`` files :func:`extract_motion` writes;
* OpenPose output: a folder of ``*_keypoints.json`` (one per frame) or one such file; BODY_25, COCO-18
  and MPI-15 models; the main person is tracked across frames;
* BVH motion capture (parsed here, forward kinematics, joint names mapped to the choreo vocabulary);
* plain ``.npy`` arrays ``(T, J, 2|3)`` in a named ``layout``.

Every clip goes through the same steps: convert to the 21 joints (:func:`choreo.skeleton.convert`),
reject it if more than half of its frames lack the core joints, interpolate gaps up to 0.5 s, resample
to 30 fps, fill what is still missing from the parent joint (confidence stays 0 there), and for 3D
clips project to the front view. Every failure is a one-line :class:`~choreo.errors.MotionError`
naming the file.
"""

from __future__ import annotations

import functools
import json
import os
import re
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, Union

import numpy as np

from . import skeleton
from .errors import ChoreoError, MotionError
from .io_utils import check_writable, load_numpy, save_npz

FPS = 30.0
MOTION_SUFFIX = ".motion.npz"
MOTION_FORMAT_VERSION = 1
MAX_GAP_SECONDS = 0.5  # gaps up to this long are interpolated linearly
MAX_MISSING_FRACTION = 0.5  # a clip with more frames than this lacking core joints is rejected
LAYOUT_NAMES = ("choreo21", "body25", "coco17", "coco18", "mpi15")
_COUNT_TO_LAYOUT = {21: "choreo21", 25: "body25", 17: "coco17", 18: "coco18", 15: "mpi15"}

PathLike = Union[str, os.PathLike]
Progress = Optional[Callable[[int, int], None]]


@dataclass
class Motion:
    """One coach clip in the 21-joint layout at ``fps`` (30 after reading)."""

    poses: np.ndarray  # (T, 21, 2) float32, y up, source units (metres, or pixels with y negated)
    confidence: np.ndarray  # (T, 21) float32: 1 measured (or the detector's score), 0 interpolated/filled
    fps: float = FPS
    joints3d: Optional[np.ndarray] = None  # (T, 21, 3) metres, y up, for 3D sources (yaw augmentation)
    estimated: np.ndarray = field(default_factory=lambda: np.zeros(skeleton.NUM_JOINTS, dtype=bool))  # (21,)
    beat_times: Optional[np.ndarray] = None  # (B,) seconds from frame 0, when the source gives beats only
    name: str = ""  # clip name (file stem, or the OpenPose folder's name)
    source: str = ""  # format read: npz-2d, npz-3d, motion-npz, openpose, bvh, npy
    style: Optional[str] = None  # the dance style, when the pack's manifest says it
    image_size: Optional[tuple[int, int]] = None  # (W, H) pixels of 2D video keypoints, when known
    music: Optional[Path] = None  # the clip's own song, when the pack's manifest has one
    music_offset_s: float = 0.0  # time in ``music`` at which frame 0 happens

    @property
    def seconds(self) -> float:
        return len(self.poses) / self.fps


# ------------------------------------------------------------------------------------------ pipeline


def _finish(
    path: Path,
    keypoints: np.ndarray,
    names,
    confidence: Optional[np.ndarray],
    fps: float,
    source: str,
    **meta,
) -> Motion:
    """Source keypoints (T, J, D) -> a checked, gap-filled, 30-fps Motion."""
    kp = np.asarray(keypoints, dtype=np.float64)
    if kp.ndim != 3 or kp.shape[2] not in (2, 3):
        raise MotionError(f"{path}: expected keypoints of shape (T, J, 2|3), got {kp.shape}")
    if len(kp) == 0:
        raise MotionError(f"{path}: the clip has no frames")
    if not np.isfinite(kp).any():
        raise MotionError(f"{path}: every coordinate is NaN: no pose to read")
    if not np.isfinite(fps) or fps <= 0:
        raise MotionError(f"{path}: invalid frame rate {fps} (pass --fps)")
    try:
        poses, conf, estimated = skeleton.convert(kp, names, confidence)
    except MotionError as exc:
        raise MotionError(f"{path}: {exc}") from None
    present = conf[:, list(skeleton.CORE_JOINTS)] > 0
    core_ok = present.all(axis=1)
    if not core_ok.any():
        raise MotionError(f"{path}: no frame has the neck, shoulders and hips: nothing to read")
    lacking = 1.0 - core_ok.mean()
    if lacking > MAX_MISSING_FRACTION:
        raise MotionError(
            f"{path}: {100 * lacking:.0f}% of the frames lack the neck, shoulders or hips "
            f"(more than {100 * MAX_MISSING_FRACTION:.0f}%): too little of the dancer to use"
        )
    poses, conf = skeleton.interpolate_gaps(poses, conf, max_gap_frames=int(round(MAX_GAP_SECONDS * fps)))
    if abs(fps - FPS) > 1e-3:
        poses = skeleton.resample(poses, fps, FPS)
        conf = skeleton.resample(conf, fps, FPS)
        conf = np.where(np.isfinite(poses).all(-1), conf, 0.0).astype(np.float32)
    try:
        poses = skeleton.fill_missing(poses, conf)
    except MotionError as exc:
        raise MotionError(f"{path}: {exc}") from None
    joints3d = None
    if poses.shape[2] == 3:
        joints3d = poses.astype(np.float32)
        poses = skeleton.project(joints3d)
    beat_times = meta.pop("beat_times", None)
    if beat_times is not None:
        beat_times = np.asarray(beat_times, dtype=np.float32).reshape(-1)
    return Motion(
        poses=poses.astype(np.float32),
        confidence=conf.astype(np.float32),
        fps=FPS,
        joints3d=joints3d,
        estimated=estimated,
        beat_times=beat_times,
        source=source,
        **meta,
    )


def _clip_name(path: Path) -> str:
    name = path.name
    if name.endswith(MOTION_SUFFIX):
        return name[: -len(MOTION_SUFFIX)]
    return path.stem if path.is_file() or path.suffix else name


# ---------------------------------------------------------------------------------------------- .npz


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
    return _finish(
        path,
        kp,
        names,
        conf,
        clip_fps,
        "npz-3d" if kp.shape[2] == 3 else "npz-2d",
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


# ------------------------------------------------------------------------------------------ OpenPose

_KEYPOINTS_RE = re.compile(r"(\d+)_keypoints\.json$")
_OPENPOSE_MODELS = {25: skeleton.BODY25_NAMES, 18: skeleton.COCO18_NAMES, 15: skeleton.MPI15_NAMES}
_HAND_MIDDLE_KNUCKLE = 9  # OpenPose hand model: 0 wrist, 1-4 thumb, 5-8 index, 9 middle-finger MCP


def _openpose_people(path: Path) -> list[dict]:
    """The people of one OpenPose JSON file: [{"pose": (K, 3), "RHand": (3,)|None, "LHand": ...}]."""
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise MotionError(f"{path}: cannot read ({exc})") from None
    except ValueError as exc:
        raise MotionError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("people"), list):
        raise MotionError(f"{path}: not OpenPose output (no 'people' list)")
    people = []
    for i, person in enumerate(data["people"]):
        flat = person.get("pose_keypoints_2d") if isinstance(person, dict) else None
        if not isinstance(flat, list) or len(flat) % 3:
            raise MotionError(f"{path}: person {i} has no valid 'pose_keypoints_2d' (x, y, score triples)")
        try:
            pose = np.asarray(flat, dtype=np.float64).reshape(-1, 3)
        except (TypeError, ValueError):
            raise MotionError(f"{path}: person {i}: 'pose_keypoints_2d' holds non-numbers") from None
        if len(pose) == 0:
            continue
        if len(pose) not in _OPENPOSE_MODELS:
            raise MotionError(f"{path}: {len(pose)} keypoints per person: not an OpenPose BODY_25, COCO or MPI model")
        entry = {"pose": pose}
        for side, key in (("R", "hand_right_keypoints_2d"), ("L", "hand_left_keypoints_2d")):
            hand = person.get(key)
            entry[side + "Hand"] = None
            if isinstance(hand, list) and len(hand) == 63:
                knuckle = np.asarray(hand, dtype=np.float64).reshape(21, 3)[_HAND_MIDDLE_KNUCKLE]
                entry[side + "Hand"] = knuckle if knuckle[2] > 0 else None
        people.append(entry)
    return people


def _person_stats(pose: np.ndarray) -> tuple[float, float]:
    """(size = bounding-box diagonal, score = size x mean confidence) of one person's (K, 3) pose."""
    ok = pose[:, 2] > 0
    if ok.sum() < 4:
        return 0.0, 0.0
    xy = pose[ok, :2]
    size = float(np.linalg.norm(xy.max(0) - xy.min(0)))
    return size, size * float(pose[ok, 2].mean())


def _pose_distance(a: np.ndarray, b: np.ndarray, size: float) -> float:
    both = (a[:, 2] > 0) & (b[:, 2] > 0)
    if both.sum() < 2 or size <= 0:
        return np.inf
    return float(np.median(np.linalg.norm(a[both, :2] - b[both, :2], axis=1))) / size


def _track_main_person(frames: list[list[dict]]) -> list[Optional[int]]:
    """Pick one person per frame, the same across frames.

    The anchor is the largest, most confident person of the whole clip (bounding-box diagonal x mean
    score); from its frame the choice is propagated forwards and backwards to the nearest person
    (median joint distance over the anchor's size < 0.25, growing while the dancer is lost). After
    half a second lost, the largest person is taken again.
    """
    chosen: list[Optional[int]] = [None] * len(frames)
    stats = [[_person_stats(p["pose"]) for p in people] for people in frames]
    best = max(((s[1], t, i) for t, ss in enumerate(stats) for i, s in enumerate(ss)), default=(0.0, -1, -1))
    if best[0] <= 0:
        return chosen
    _, anchor, index = best
    chosen[anchor] = index
    for order in (range(anchor + 1, len(frames)), range(anchor - 1, -1, -1)):
        ref = frames[anchor][index]["pose"]
        ref_size = stats[anchor][index][0]
        lost = 0
        for t in order:
            people = frames[t]
            if not people:
                lost += 1
                continue
            dists = [_pose_distance(p["pose"], ref, ref_size) for p in people]
            i = int(np.argmin(dists))
            if dists[i] < 0.25 + 0.02 * lost:
                pick = i
            elif lost >= 15 and max(s[1] for s in stats[t]) > 0:
                pick = int(np.argmax([s[1] for s in stats[t]]))
            else:
                lost += 1
                continue
            chosen[t] = pick
            lost = 0
            if stats[t][pick][0] > 0:  # a person with too few joints is taken but does not become the reference
                ref, ref_size = people[pick]["pose"], stats[t][pick][0]
    return chosen


def _openpose_files(folder: Path) -> list[Path]:
    return sorted(folder.glob("*_keypoints.json"))


def _read_openpose(path: Path, fps: Optional[float]) -> Motion:
    if path.is_dir():
        files = _openpose_files(path)
        if not files:
            raise MotionError(f"{path}: folder without OpenPose '*_keypoints.json' files")
        numbers = [_KEYPOINTS_RE.search(f.name) for f in files]
        if all(numbers):
            idx = [int(m.group(1)) for m in numbers]
            order = np.argsort(idx, kind="stable")
            files = [files[i] for i in order]
            idx = [idx[i] for i in order]
            frame_of = [i - idx[0] for i in idx]  # missing numbers become empty frames
        else:
            frame_of = list(range(len(files)))
        n_frames = frame_of[-1] + 1
    else:
        files, frame_of, n_frames = [path], [0], 1
    frames: list[list[dict]] = [[] for _ in range(n_frames)]
    n_keypoints = None
    for f, t in zip(files, frame_of):
        people = _openpose_people(f)
        for p in people:
            if n_keypoints is None:
                n_keypoints = len(p["pose"])
            elif len(p["pose"]) != n_keypoints:
                raise MotionError(f"{f}: {len(p['pose'])} keypoints per person, earlier frames have {n_keypoints}")
        frames[t] = people
    if n_keypoints is None:
        raise MotionError(f"{path}: no person detected in any of its {len(files)} OpenPose frame(s)")
    chosen = _track_main_person(frames)
    if all(c is None for c in chosen):
        raise MotionError(f"{path}: no person with enough detected joints in any frame")
    names = list(_OPENPOSE_MODELS[n_keypoints]) + ["RHand", "LHand"]
    kp = np.full((n_frames, len(names), 2), np.nan)
    conf = np.zeros((n_frames, len(names)))
    for t, c in enumerate(chosen):
        if c is None:
            continue
        person = frames[t][c]
        pose = person["pose"]
        kp[t, :n_keypoints], conf[t, :n_keypoints] = pose[:, :2], pose[:, 2]
        for k, side in ((n_keypoints, "RHand"), (n_keypoints + 1, "LHand")):
            if person[side] is not None:
                kp[t, k], conf[t, k] = person[side][:2], person[side][2]
    kp[conf <= 0] = np.nan  # OpenPose writes (0, 0, 0) for an undetected part
    kp[..., 1] = -kp[..., 1]  # image y down -> y up
    return _finish(path, kp, names, conf, fps or FPS, "openpose", name=_clip_name(path) if path.is_file() else path.name)


# ----------------------------------------------------------------------------------------------- BVH


@dataclass
class BvhJoint:
    name: str
    parent: int  # index into the joint list, -1 for a root
    offset: np.ndarray  # (3,) in file units
    channels: list[str]  # e.g. ["Xposition", ..., "Zrotation", "Xrotation", "Yrotation"]
    end_site: bool = False


_CHANNELS = {"xposition", "yposition", "zposition", "xrotation", "yrotation", "zrotation"}


def parse_bvh(path: PathLike) -> tuple[list[BvhJoint], np.ndarray, float]:
    """A BVH file -> (joints in file order, motion ``(F, C)`` float64, frame time in seconds).

    Syntax errors raise MotionError naming the file and the line.
    """
    path = Path(path)
    try:
        text = path.read_text(errors="strict")
    except UnicodeDecodeError:
        raise MotionError(f"{path}: not a BVH text file") from None
    except OSError as exc:
        raise MotionError(f"{path}: cannot read ({exc.strerror or exc})") from None
    lines = text.splitlines()

    def err(line_no: int, what: str) -> MotionError:
        return MotionError(f"{path}: BVH syntax error at line {line_no}: {what}")

    tokens: list[tuple[str, int]] = []
    motion_line = None
    for n, line in enumerate(lines, 1):
        words = line.split()
        if words and words[0].upper() == "MOTION":
            motion_line = n
            break
        tokens.extend((w, n) for w in words)
    if not tokens or tokens[0][0].upper() != "HIERARCHY":
        raise err(tokens[0][1] if tokens else 1, "the file does not start with HIERARCHY (not a BVH file)")
    if motion_line is None:
        raise err(len(lines), "no MOTION section")

    joints: list[BvhJoint] = []
    pos = 1

    def take(expect: Optional[str] = None) -> tuple[str, int]:
        nonlocal pos
        if pos >= len(tokens):
            raise err(motion_line, f"unexpected end of the hierarchy (expected {expect or 'more'})")
        tok = tokens[pos]
        pos += 1
        if expect is not None and tok[0].upper() != expect.upper():
            raise err(tok[1], f"expected {expect!r}, found {tok[0]!r}")
        return tok

    def number(tok: tuple[str, int]) -> float:
        try:
            value = float(tok[0])
        except ValueError:
            raise err(tok[1], f"expected a number, found {tok[0]!r}") from None
        if not np.isfinite(value):
            raise err(tok[1], f"non-finite number {tok[0]!r}")
        return value

    def joint(parent: int, name: str, end_site: bool) -> None:
        take("{")
        index = len(joints)
        offset_tok = take("OFFSET")
        values = [take() for _ in range(3)]
        if any(tok[1] != offset_tok[1] for tok in values) and not all(_is_float(tok[0]) for tok in values):
            raise err(offset_tok[1], "OFFSET needs 3 numbers")
        offset = np.array([number(tok) for tok in values])
        channels: list[str] = []
        if not end_site:
            kw = take()
            if kw[0].upper() == "CHANNELS":
                count_tok = take()
                count = number(count_tok)
                if count != int(count) or count < 0:
                    raise err(count_tok[1], f"bad channel count {count_tok[0]!r}")
                for _ in range(int(count)):
                    ch = take()
                    if ch[0].lower() not in _CHANNELS:
                        raise err(ch[1], f"unknown channel {ch[0]!r}")
                    channels.append(ch[0])
            else:
                pos_back()
        joints.append(BvhJoint(name=name, parent=parent, offset=offset, channels=channels, end_site=end_site))
        while True:
            tok = take()
            word = tok[0].upper()
            if word == "}":
                return
            if end_site:
                raise err(tok[1], f"expected '}}' to close the End Site, found {tok[0]!r}")
            if word == "JOINT":
                joint(index, take()[0], False)
            elif word == "END":
                take("Site")
                joint(index, f"{name}_End", True)
            else:
                raise err(tok[1], f"expected JOINT, End Site or '}}', found {tok[0]!r}")

    def pos_back() -> None:
        nonlocal pos
        pos -= 1

    while pos < len(tokens):
        tok = take()
        if tok[0].upper() != "ROOT":
            raise err(tok[1], f"expected ROOT, found {tok[0]!r}")
        joint(-1, take()[0], False)
    if not joints:
        raise err(motion_line, "the hierarchy has no joints")

    # MOTION: "Frames: N", "Frame Time: t", then N rows of numbers.
    body = [(n, line) for n, line in enumerate(lines[motion_line:], motion_line + 1) if line.strip()]
    if len(body) < 2:
        raise err(motion_line, "MOTION needs 'Frames:' and 'Frame Time:' lines")
    (n1, l1), (n2, l2) = body[0], body[1]
    m1 = re.match(r"\s*Frames:\s*(\d+)\s*$", l1, re.I)
    m2 = re.match(r"\s*Frame\s+Time:\s*([0-9.eE+-]+)\s*$", l2, re.I)
    if not m1:
        raise err(n1, f"expected 'Frames: <count>', found {l1.strip()[:40]!r}")
    if not m2:
        raise err(n2, f"expected 'Frame Time: <seconds>', found {l2.strip()[:40]!r}")
    n_frames = int(m1.group(1))
    try:
        frame_time = float(m2.group(1))
    except ValueError:
        raise err(n2, f"bad frame time {m2.group(1)!r}") from None
    if not (frame_time > 0 and np.isfinite(frame_time)):
        raise err(n2, f"frame time must be > 0, got {m2.group(1)}")
    n_channels = sum(len(j.channels) for j in joints)
    rows = body[2:]
    if len(rows) < n_frames:
        raise err(rows[-1][0] if rows else n2, f"'Frames: {n_frames}' but only {len(rows)} rows of motion")
    rows = rows[:n_frames]
    try:
        motion = np.array(" ".join(line for _, line in rows).split(), dtype=np.float64)
    except ValueError:
        motion = None
    if motion is None or motion.size != n_frames * n_channels:
        for n, line in rows:  # find the first bad row for the message
            words = line.split()
            if len(words) != n_channels:
                raise err(n, f"{len(words)} values in a motion row, the hierarchy has {n_channels} channels")
            try:
                [float(w) for w in words]
            except ValueError:
                bad = next(w for w in words if not _is_float(w))
                raise err(n, f"not a number: {bad!r}") from None
    motion = motion.reshape(n_frames, n_channels)
    return joints, motion, frame_time


def _is_float(word: str) -> bool:
    try:
        float(word)
        return True
    except ValueError:
        return False


def _axis_rotations(axis: str, degrees: np.ndarray) -> np.ndarray:
    """(F,) angles -> (F, 3, 3) rotation matrices about x, y or z."""
    a = np.deg2rad(degrees)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    i = "xyz".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    R[:, i, i] = 1.0
    R[:, j, j], R[:, j, k] = c, -s
    R[:, k, j], R[:, k, k] = s, c
    return R


def bvh_forward_kinematics(joints: list[BvhJoint], motion: np.ndarray) -> np.ndarray:
    """Global joint positions ``(F, n_joints, 3)`` in file units (end sites included).

    Each joint's local transform is its OFFSET plus its position channels, then its rotation channels
    applied in the order listed (``Zrotation Xrotation Yrotation`` -> R = Rz Rx Ry), as BVH defines.
    """
    F = len(motion)
    positions = np.zeros((F, len(joints), 3))
    rotations = np.zeros((len(joints), F, 3, 3))
    column = 0
    for index, j in enumerate(joints):
        translation = np.broadcast_to(j.offset, (F, 3)).copy()
        R = np.broadcast_to(np.eye(3), (F, 3, 3)).copy()
        for ch in j.channels:
            values = motion[:, column]
            column += 1
            axis = ch[0].lower()
            if ch.lower().endswith("position"):
                translation[:, "xyz".index(axis)] += values
            else:
                R = R @ _axis_rotations(axis, values)
        if j.parent < 0:
            positions[:, index] = translation
            rotations[index] = R
        else:
            Rp = rotations[j.parent]
            positions[:, index] = positions[:, j.parent] + np.einsum("fij,fj->fi", Rp, translation)
            rotations[index] = Rp @ R
    return positions


def _split_side(name: str) -> tuple[Optional[str], str]:
    """'LeftUpLeg' -> ('L', 'upleg'); 'mixamorig:RightHand' -> ('R', 'hand'); 'Hips' -> (None, 'hips')."""
    raw = name.split(":")[-1]
    low = raw.lower()
    for suffix, side in ((".l", "L"), ("_l", "L"), (".r", "R"), ("_r", "R")):
        if low.endswith(suffix):
            return side, re.sub(r"[^a-z0-9]", "", low[: -len(suffix)])
    low = re.sub(r"[^a-z0-9]", "", low)
    for prefix, side in (("left", "L"), ("right", "R")):
        if low.startswith(prefix):
            return side, low[len(prefix):]
    if low[:1] in ("l", "r") and low[1:] in _SIDED_PARTS:
        return low[0].upper(), low[1:]
    return None, low


_SIDED_PARTS = {
    **dict.fromkeys(("upleg", "thigh", "upperleg", "hip", "femur"), "Hip"),
    **dict.fromkeys(("leg", "knee", "shin", "calf", "lowerleg", "tibia"), "Knee"),
    **dict.fromkeys(("foot", "ankle"), "Ankle"),
    **dict.fromkeys(("toebase", "toe", "toes", "ball"), "Toe"),
    **dict.fromkeys(("arm", "upperarm", "humerus"), "Shoulder"),
    "shoulder": "ShoulderOrClavicle",
    **dict.fromkeys(("forearm", "elbow", "lowerarm"), "Elbow"),
    **dict.fromkeys(("hand", "wrist"), "Wrist"),
    **dict.fromkeys(("handmiddle1", "middle1", "handmiddle", "fingerbase", "middleproximal"), "Hand"),
    "eye": "Eye",
    "heel": "Heel",
}
_CENTER_PARTS = {"neck": "Neck", "head": "Head", "headtop": "HeadTop", "headend": "HeadTop", "spine": "Spine",
                 "chest": "Chest", "upperchest": "Chest", "spine1": "Chest", "hips": "MidHip", "pelvis": "MidHip"}  # fmt: skip


def bvh_joint_map(joints: list[BvhJoint]) -> dict[str, int]:
    """Choreo vocabulary name -> index of the BVH joint that is it (see :func:`read_motion` for the rules)."""
    found: dict[str, int] = {}
    clavicle: dict[str, int] = {}
    for i, j in enumerate(joints):
        if j.end_site:
            continue
        side, part = _split_side(j.name)
        if side is not None and part in _SIDED_PARTS:
            role = _SIDED_PARTS[part]
            if role == "ShoulderOrClavicle":
                clavicle.setdefault(side, i)
                continue
            found.setdefault(f"{side}{role}", i)
        elif side is None and part in _CENTER_PARTS:
            found.setdefault(_CENTER_PARTS[part], i)
    for side, i in clavicle.items():
        # "LeftShoulder" is the clavicle when a "LeftArm" exists (Mixamo/CMU), else the shoulder joint.
        found.setdefault(f"{side}Shoulder", i)
    # End sites stand in for a hand / toe / head top the skeleton does not name.
    for i, j in enumerate(joints):
        if not j.end_site or np.linalg.norm(j.offset) < 1e-9:
            continue
        parent = j.parent
        for name, role in ((n, n[1:]) for n in list(found)):
            if found[name] != parent:
                continue
            target = {"Wrist": "Hand", "Ankle": "Toe"}.get(role) if name[0] in "RL" else None
            if target:
                found.setdefault(name[0] + target, i)
            elif name == "Head":
                found.setdefault("HeadTop", i)
    # MidHip is the midpoint of the hips when both exist (convert derives it); a root "Hips" is used
    # only when the hip joints are missing.
    if "RHip" in found and "LHip" in found:
        found.pop("MidHip", None)
    return found


_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}


def _bvh_unit_scale(joints: list[BvhJoint], names: dict[str, int]) -> float:
    """Metres per file unit, from the rest leg length (hip -> knee -> ankle), assumed ~0.8 m."""
    legs = []
    for side in "RL":
        if all(f"{side}{p}" in names for p in ("Hip", "Knee", "Ankle")):
            legs.append(
                np.linalg.norm(joints[names[f"{side}Knee"]].offset) + np.linalg.norm(joints[names[f"{side}Ankle"]].offset)
            )
    if not legs or max(legs) <= 0:
        return 1.0
    leg = float(np.mean(legs))
    return min(_UNITS.values(), key=lambda f: abs(np.log(leg * f / 0.8)))


def _read_bvh(path: Path, fps: Optional[float]) -> Motion:
    joints, motion, frame_time = parse_bvh(path)
    if len(motion) == 0:
        raise MotionError(f"{path}: the BVH has no frames")
    names = bvh_joint_map(joints)
    positions = bvh_forward_kinematics(joints, motion) * _bvh_unit_scale(joints, names)
    vocab = sorted(names, key=lambda n: names[n])
    kp = positions[:, [names[n] for n in vocab]]
    clip_fps = fps or 1.0 / frame_time
    if abs(clip_fps - FPS) < 0.01:
        clip_fps = FPS
    return _finish(path, kp, vocab, None, clip_fps, "bvh", name=_clip_name(path))


# ----------------------------------------------------------------------------------------------- .npy


def _read_npy(path: Path, layout: Optional[str], fps: Optional[float]) -> Motion:
    try:
        array = load_numpy(path, archive=False)
    except (OSError, ValueError, EOFError) as exc:
        raise MotionError(f"{path}: not a readable .npy array ({exc})") from None
    if not np.issubdtype(array.dtype, np.number):
        raise MotionError(f"{path}: array of {array.dtype}, expected numbers")
    if array.ndim != 3 or array.shape[2] not in (2, 3):
        raise MotionError(
            f"{path}: array of shape {array.shape}, expected (frames, joints, 2 or 3) "
            "(a dance of choreo generate is (T, 21, 2))"
        )
    joints = array.shape[1]
    if layout is None:
        layout = _COUNT_TO_LAYOUT.get(joints)
        if layout is None:
            raise MotionError(f"{path}: {joints} joints match no known layout (use --layout: {', '.join(LAYOUT_NAMES)})")
    if layout not in skeleton.LAYOUTS:
        raise MotionError(f"{path}: unknown layout {layout!r} (choose {', '.join(LAYOUT_NAMES)})")
    names = skeleton.LAYOUTS[layout]
    if joints != len(names):
        guess = _COUNT_TO_LAYOUT.get(joints)
        hint = f" (try --layout {guess})" if guess else ""
        raise MotionError(f"{path}: {joints} joints, but layout {layout} has {len(names)}{hint}")
    kp = array.astype(np.float64)
    conf = None
    if layout == "choreo21":
        source = "npy"  # 2D: x, y up (model space or any units); 3D: x, y up, z
    elif kp.shape[2] == 3:
        # OpenPose/COCO arrays with a third column are (x, y, score) in pixels, y down.
        conf = kp[..., 2]
        kp = kp[..., :2].copy()
        kp[conf <= 0] = np.nan
        kp[..., 1] = -kp[..., 1]
        source = "npy"
    else:
        kp = kp.copy()
        kp[..., 1] = -kp[..., 1]  # pixels, y down -> y up
        source = "npy"
    return _finish(path, kp, names, conf, fps or FPS, source, name=_clip_name(path))


# ------------------------------------------------------------------------------------------- public


def read_motion(path: PathLike, layout: Optional[str] = None, fps: Optional[float] = None) -> Motion:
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
    raise MotionError(
        f"{path}: unknown motion format {suffix or '(no extension)'!r} "
        "(expected .npz, .npy, .bvh, an OpenPose .json or an OpenPose output folder)"
    )


def _looks_like_clip(path: Path) -> bool:
    """Cheap check that a file in a folder scan is a clip (broken files count, so they get reported)."""
    suffix = path.suffix.lower()
    try:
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


def find_motion_inputs(path: PathLike) -> list[Path]:
    """The clips under ``path``: a file -> [file]; an OpenPose folder -> [folder]; a folder -> every clip
    inside it (recursively, sorted: .npz/.npy that hold keypoints, .bvh, OpenPose .json files and
    OpenPose output folders). Hidden files and folders are skipped. A missing path raises MotionError.
    """
    path = Path(path)
    if not path.exists():
        raise MotionError(f"{path}: no such file or folder")
    if path.is_file():
        return [path]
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
    return sorted(found)


def motion_output_path(clip: Path, out_dir: PathLike) -> Path:
    """``<out_dir>/<clip name>.motion.npz``."""
    return Path(out_dir) / f"{_clip_name(clip)}{MOTION_SUFFIX}"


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


def extract_motion(
    path: PathLike,
    out_dir: PathLike,
    force: bool = False,
    layout: Optional[str] = None,
    fps: Optional[float] = None,
    progress: Progress = None,
) -> tuple[list[Path], list[tuple[str, str]]]:
    """Write ``<out_dir>/<clip name>.motion.npz`` (model space) for every clip of :func:`find_motion_inputs`.

    Returns ``(written, failures)``: the paths written and ``(clip, reason)`` for every clip that could
    not be read or written (an existing output without ``force`` is a failure; two clips with the same
    name in one call are a failure for the second). A clip that fails does not stop the others. When
    ``path`` is a single file (or OpenPose folder), its failure is raised as the MotionError/OutputError
    instead. A folder without any clip raises MotionError. ``progress(done, total)`` after each clip.
    """
    path = Path(path)
    clips = find_motion_inputs(path)
    single = path.is_file() or clips == [path]
    if not clips:
        raise MotionError(f"{path}: no motion clips found (.npz, .npy, .bvh, OpenPose .json or folders)")
    written: list[Path] = []
    failures: list[tuple[str, str]] = []
    seen: dict[Path, Path] = {}
    for i, clip in enumerate(clips):
        out_path = motion_output_path(clip, out_dir)
        try:
            if out_path in seen:
                raise MotionError(f"{clip}: same clip name as {seen[out_path]} (both would write {out_path.name})")
            check_writable(out_path, force)
            motion = read_motion(clip, layout=layout, fps=fps)
            written.append(write_motion_features(motion, out_path, force=force))
            seen[out_path] = clip
        except ChoreoError as exc:
            if single:
                raise
            failures.append((str(clip), str(exc)))
        if progress:
            progress(i + 1, len(clips))
    return written, failures
