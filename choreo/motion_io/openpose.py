"""OpenPose output: a folder of ``*_keypoints.json`` (one per frame) or one such file.

BODY_25, COCO-18 and MPI-15 models; the main person is tracked across frames.

choreo's own exports (``choreo export --format openpose-json``) write 1.0 in every triple, for the
ControlNet editors' loader that drops points below 1.0, and the true confidences in the person's
``choreo_pose_confidence`` (one per keypoint) and ``choreo_hand_{left,right}_confidence``: when those
are there, they are the confidences read. A point whose triple says 0 (missing, or removed in an editor
that kept choreo's fields) stays missing; a point with a triple score but 0 in choreo's field (added in an
editor) keeps the triple's score.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Optional

import numpy as np

from .. import skeleton
from ..errors import MotionError
from .common import FPS, Motion, _clip_name, _finish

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
        own = _choreo_confidence(path, i, person.get("choreo_pose_confidence"), len(pose))
        if own is not None:
            pose[:, 2] = np.where((pose[:, 2] > 0) & (own > 0), own, pose[:, 2])
        entry = {"pose": pose}
        for side, key in (("R", "hand_right"), ("L", "hand_left")):
            hand = person.get(f"{key}_keypoints_2d")
            entry[side + "Hand"] = None
            if isinstance(hand, list) and len(hand) == 63:
                try:
                    knuckle = np.asarray(hand, dtype=np.float64).reshape(21, 3)[_HAND_MIDDLE_KNUCKLE]
                except (TypeError, ValueError):
                    raise MotionError(f"{path}: person {i}: '{key}_keypoints_2d' holds non-numbers") from None
                if knuckle[2] > 0:
                    hand_own = _choreo_confidence(path, i, person.get(f"choreo_{key}_confidence"), None)
                    if hand_own is not None and hand_own > 0:
                        knuckle[2] = hand_own
                    entry[side + "Hand"] = knuckle
        people.append(entry)
    return people


def _choreo_confidence(path: Path, person: int, value, n: Optional[int]):
    """choreo's own confidence field of a person (``n`` values, or one number when ``n`` is None), or None
    when the file has none; a field that is there but not confidences is an error, never guessed around."""
    if value is None:
        return None
    what = "choreo_pose_confidence" if n is not None else "choreo_hand_*_confidence"
    try:
        conf = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        conf = None
    if conf is None or conf.shape != ((n,) if n is not None else ()) or not (np.isfinite(conf).all() and
                                                                             ((conf >= 0) & (conf <= 1)).all()):
        size = f"{n} numbers (one per keypoint)" if n is not None else "a number"
        raise MotionError(f"{path}: person {person}: '{what}' is not {size} from 0 to 1")
    return conf if n is not None else float(conf)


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
