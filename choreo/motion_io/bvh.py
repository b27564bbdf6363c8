"""BVH motion capture: parsed here, forward kinematics, joint names mapped to the choreo vocabulary."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..errors import MotionError
from .common import FPS, Motion, PathLike, _clip_name, _finish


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
    if not np.isfinite(motion).all():  # "inf" and "nan" are numbers to float(): not to a BVH
        row = int(np.flatnonzero(~np.isfinite(motion).all(axis=1))[0])
        bad = next(w for w in rows[row][1].split() if not np.isfinite(float(w)))
        raise err(rows[row][0], f"not a finite number: {bad!r}")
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
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is checked just below, in words
        positions = bvh_forward_kinematics(joints, motion) * _bvh_unit_scale(joints, names)
    if not np.isfinite(positions).all():
        raise MotionError(f"{path}: motion values out of range (up to {np.abs(motion).max():.3g}): the joint positions "
                          "overflow (a corrupt file?)")
    vocab = sorted(names, key=lambda n: names[n])
    kp = positions[:, [names[n] for n in vocab]]
    clip_fps = fps or 1.0 / frame_time
    if abs(clip_fps - FPS) < 0.01:
        clip_fps = FPS
    return _finish(path, kp, vocab, None, clip_fps, "bvh", name=_clip_name(path))
