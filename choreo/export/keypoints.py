"""21 joints -> the keypoints of an OpenPose layout (BODY_25, COCO-18), with the points choreo does not have
derived by rule, and the confidence written for each."""

from __future__ import annotations

from typing import Optional

import numpy as np

from .. import skeleton
from ..errors import OutputError
from .source import DanceSource

OPENPOSE_LAYOUTS: tuple[str, ...] = ("body25", "coco18")
ESTIMATED_CONFIDENCE = 0.5  # a joint the dance's flags mark as estimated (not measured)
DERIVED_CONFIDENCE = 0.5  # a point this module derives (eyes, heels, toes of BODY_25), times its sources'

# Rules for the points a layout has and choreo does not (in torso lengths or as fractions; 2D, y up).
EYE_TOWARDS_EAR = 0.45  # an eye sits this far from the nose towards its ear ...
EYE_ABOVE_NOSE = 0.06  # ... and this many torso lengths above the nose, along neck -> nose
TOE_HALF_SPREAD = 0.04  # big and small toe either side of choreo's toe, across the foot (their mean = the toe)
HEEL_SHIN = 0.12  # heel = ankle + 0.12 * (ankle - knee): just below the ankle in a front view

_J = skeleton.JOINT_INDEX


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
