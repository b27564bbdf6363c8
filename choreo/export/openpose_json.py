"""``openpose-json``: ``<stem>_<12-digit frame>_keypoints.json`` per frame in OpenPose's schema.

Beside OpenPose's keys each file has ``canvas_width`` / ``canvas_height`` (the ControlNet editors' JSON
loader needs them), and every written point has confidence 1.0: that loader drops any point below 1.0.
choreo's own confidences (the dance's, 0.5 for estimated joints, derived points lower) go in the person's
``choreo_pose_confidence`` (one per keypoint, the layout's order) and ``choreo_hand_{left,right}_confidence``.
"""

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


DRAWN_CONFIDENCE = 1.0  # what a present point gets in the triples: the ControlNet loader keeps only >= 1.0


def _triples(kp: np.ndarray, kc: np.ndarray) -> list:
    flat = []
    for (x, y), c in zip(kp, kc):
        flat += [round_px(x), round_px(y), DRAWN_CONFIDENCE] if c > 0 else [0, 0, 0]
    return flat


def _confidences(kc: np.ndarray) -> list:
    return [round(float(c), 4) if c > 0 else 0 for c in kc]


def _write_openpose(
    tmp: Path, stem: str, pixels: np.ndarray, conf: np.ndarray, layout: str, size: tuple[int, int], progress: Progress
) -> int:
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
                flat[3 * _HAND_KNUCKLE : 3 * _HAND_KNUCKLE + 3] = [round_px(hp[t, 0]), round_px(hp[t, 1]), DRAWN_CONFIDENCE]
            person[key] = flat
        for key in ("pose_keypoints_3d", "face_keypoints_3d", "hand_left_keypoints_3d", "hand_right_keypoints_3d"):
            person[key] = []
        person["choreo_pose_confidence"] = _confidences(kc[t])
        for key in ("hand_left", "hand_right"):
            person[f"choreo_{key}_confidence"] = _confidences(hands[f"{key}_keypoints_2d"][1][t : t + 1])[0]
        doc = {"version": 1.3, "canvas_width": int(size[0]), "canvas_height": int(size[1]), "people": [person]}
        (tmp / frame_name(stem, t, "_keypoints.json")).write_text(json.dumps(doc, separators=(",", ":")))
        if progress and (t % 100 == 99 or t == T - 1):
            progress(t + 1, T)
    return T
