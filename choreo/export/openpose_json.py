"""``openpose-json``: ``<stem>_<12-digit frame>_keypoints.json`` per frame in OpenPose's schema."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .. import skeleton
from .folders import frame_name
from .keypoints import openpose_keypoints
from .pixels import round_px
from .source import Progress

_J = skeleton.JOINT_INDEX
_HAND_POINTS = 21
_HAND_KNUCKLE = 9  # OpenPose hand model: 0 wrist, 1-4 thumb, 5-8 index, 9 middle-finger knuckle


def _triples(kp: np.ndarray, kc: np.ndarray) -> list:
    flat = []
    for (x, y), c in zip(kp, kc):
        flat += [round_px(x), round_px(y), round(float(c), 4)] if c > 0 else [0, 0, 0]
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
                flat[3 * _HAND_KNUCKLE : 3 * _HAND_KNUCKLE + 3] = [round_px(hp[t, 0]), round_px(hp[t, 1]), round(float(hc[t]), 4)]
            person[key] = flat
        for key in ("pose_keypoints_3d", "face_keypoints_3d", "hand_left_keypoints_3d", "hand_right_keypoints_3d"):
            person[key] = []
        doc = {"version": 1.3, "people": [person]}
        (tmp / frame_name(stem, t, "_keypoints.json")).write_text(json.dumps(doc, separators=(",", ":")))
        if progress and (t % 100 == 99 or t == T - 1):
            progress(t + 1, T)
    return T
