"""Converters from other joint sets (OpenPose BODY_25, COCO-17/18, MPI-15, the pack's names) to the
21-joint layout, with the documented rules for the joints a source lacks (:func:`convert`)."""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from ..errors import MotionError
from .layout import _J, JOINTS, NUM_JOINTS

#: OpenPose BODY_25 output order.
BODY25_NAMES: tuple[str, ...] = (
    "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "MidHip", "RHip", "RKnee",
    "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar", "LBigToe", "LSmallToe", "LHeel",
    "RBigToe", "RSmallToe", "RHeel",
)  # fmt: skip
#: COCO-17 order (MS COCO, AIST++ keypoints2d).
COCO17_NAMES: tuple[str, ...] = (
    "Nose", "LEye", "REye", "LEar", "REar", "LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist", "RWrist",
    "LHip", "RHip", "LKnee", "RKnee", "LAnkle", "RAnkle",
)  # fmt: skip
#: OpenPose COCO-18 order (COCO-17 plus Neck, in OpenPose's order).
COCO18_NAMES: tuple[str, ...] = (
    "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "RHip", "RKnee", "RAnkle",
    "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar",
)  # fmt: skip
#: OpenPose MPI-15 order.
MPI15_NAMES: tuple[str, ...] = (
    "Head", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "RHip", "RKnee", "RAnkle",
    "LHip", "LKnee", "LAnkle", "Chest",
)  # fmt: skip
LAYOUTS: dict[str, tuple[str, ...]] = {
    "choreo21": JOINTS,
    "body25": BODY25_NAMES,
    "coco17": COCO17_NAMES,
    "coco18": COCO18_NAMES,
    "mpi15": MPI15_NAMES,
}

# Constants of the estimation rules in :func:`convert` (see its docstring for where they come from).
HAND_FOREARM_RATIO = 0.36  # |Hand - Wrist| / |Wrist - Elbow|, median on the Motorica mocap (R 0.355, L 0.361)
TOE_SHIN_2D = 0.25  # 2D toe offset along (Ankle - Knee), least squares on front projections of human mocap
TOE_SHIN_3D = 0.29  # 3D: the same along the shin ...
TOE_FORWARD_3D = 0.27  # ... plus this many torso lengths along the hips' facing direction
EAR_HALF_SPACING = 0.14  # half the ear-to-ear distance, in torso lengths (head breadth ~15 cm, torso ~52 cm)
NOSE_FORWARD = 0.20  # nose tip in front of the head centre, in torso lengths (~10 cm)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.where(n > 1e-12, n, np.nan)


def convert(
    keypoints: np.ndarray, joint_names: Sequence[str], confidence: Optional[np.ndarray] = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Any named joint set ``(T, J, D)`` (D = 2 or 3) -> the 21-joint layout.

    Returns ``poses (T, 21, D)`` float32 (NaN where missing), ``confidence (T, 21)`` float32 and
    ``estimated (21,)`` bool (True for joints the source lacks and that were estimated, not measured).
    Names are the pack's vocabulary (OpenPose BODY_25 names plus Head, HeadTop, RHand, LHand, Spine,
    Chest, RToe, LToe); a joint counts as present when it has at least one frame with confidence > 0.
    A joint NaN or of confidence 0 in a frame is missing in that frame. The confidence of a derived
    joint is the smallest confidence of the joints it is computed from. Coordinates are used as given
    (y up or down does not matter: every rule is a linear combination or uses the source's own axes,
    except the 3D facing direction, which assumes +y up as in the pack).

    Rules for joints the source lacks, in order (T below is the clip's median torso |Neck - MidHip|):

    Exact (not flagged as estimated):
      * Neck = mean(LShoulder, RShoulder) (the COCO convention; the pack's AIST++ clips already have it).
      * MidHip = mean(LHip, RHip).
      * R/LToe = mean(BigToe, SmallToe) of that foot (OpenPose BODY_25), or the one of them present in a
        frame where the other is missing.

    Estimated (flagged):
      * R/LHand = Wrist + 0.36 * (Wrist - Elbow): the hand continues the forearm. 0.36 is the median
        ratio |Hand - Wrist| / |Wrist - Elbow| on the Motorica mocap clips (R 0.355, L 0.361; the MMD
        anime models have 0.53, stylised proportions, not used).
      * R/LToe without any foot point (COCO, AIST++): 2D: Toe = Ankle + 0.25 * (Ankle - Knee), i.e. the
        toe sits below the ankle in the continuation of the shin, as a foot pointing at a front camera
        does. 0.25 is the least-squares fit of (Toe - Ankle) on (Ankle - Knee) over front projections of
        the pack's human mocap (Motorica toe base 0.19, Dance with Melody front foot point 0.31; mean).
        3D: Toe = Ankle + 0.29 * (Ankle - Knee) + 0.27 T * hips' facing direction (the same fit in 3D).
      * Nose without a nose point: 3D: head centre + 0.20 T along the head's facing direction. The head
        centre is Head (else the mean of the ears, else of the eyes); the facing direction is
        (mean(eyes) - Head) when the eyes are known, else lateral x up with lateral = LShoulder -
        RShoulder and up = Head - Neck (so a bowed head looks down). 2D: the nose is put at the head
        centre (a front view cannot tell where the face points).
      * R/LEar without ear points: head centre (Head, else the mean of the eyes, else the Nose) +-
        0.14 T * lateral. 3D: lateral is the unit LEye - REye (eyes known), else the unit LShoulder -
        RShoulder, made square to the neck (Head - Neck). 2D: (LShoulder - RShoulder) scaled to 0.14 T
        by the clip's median shoulder width, which foreshortens the ears with the shoulders. 0.14 T (half a 15 cm head breadth on a 52 cm torso) and 0.20 T are
        anthropometric guesses: no pack clip has 3D ears or a 3D nose to measure them on.

    A source without shoulders, elbows, wrists, hips, knees, ankles, or any head point raises MotionError.
    """
    kp = np.asarray(keypoints, dtype=np.float64)
    names = [str(n) for n in joint_names]
    if kp.ndim != 3 or kp.shape[2] not in (2, 3):
        raise MotionError(f"keypoints must have shape (T, J, 2|3), got {kp.shape}")
    T, J, D = kp.shape
    if len(names) != J:
        raise MotionError(f"{J} joints in the keypoints but {len(names)} joint names")
    if len(set(names)) != J:
        dup = sorted({n for n in names if names.count(n) > 1})
        raise MotionError(f"duplicate joint names: {', '.join(dup)}")
    conf = np.ones((T, J)) if confidence is None else np.asarray(confidence, dtype=np.float64).copy()
    if conf.shape != (T, J):
        raise MotionError(f"confidence must have shape {(T, J)}, got {conf.shape}")
    valid = np.isfinite(kp).all(-1) & np.isfinite(conf) & (conf > 0)
    kp = np.where(valid[..., None], kp, np.nan)
    conf = np.where(valid, conf, 0.0)
    src = {n: i for i, n in enumerate(names) if valid[:, i].any()}

    out = np.full((T, NUM_JOINTS, D), np.nan)
    out_conf = np.zeros((T, NUM_JOINTS))
    estimated = np.zeros(NUM_JOINTS, dtype=bool)

    def has(name: str) -> bool:
        return name in src

    def get(name: str) -> tuple[np.ndarray, np.ndarray]:
        i = src[name]
        return kp[:, i], conf[:, i]

    def have_out(name: str) -> bool:
        return bool((out_conf[:, _J[name]] > 0).any())

    def put(name: str, xyz: np.ndarray, c: np.ndarray, is_estimate: bool) -> None:
        j = _J[name]
        ok = np.isfinite(xyz).all(-1)
        out[:, j] = np.where(ok[:, None], xyz, np.nan)
        out_conf[:, j] = np.where(ok, c, 0.0)
        estimated[j] = is_estimate

    def mean_of(a: str, b: str) -> tuple[np.ndarray, np.ndarray]:
        (pa, ca), (pb, cb) = get(a), get(b)
        return (pa + pb) / 2, np.minimum(ca, cb)

    for name in JOINTS:
        if has(name):
            put(name, *get(name), False)

    if not have_out("Neck") and has("LShoulder") and has("RShoulder"):
        put("Neck", *mean_of("LShoulder", "RShoulder"), False)
    if not have_out("MidHip") and has("LHip") and has("RHip"):
        put("MidHip", *mean_of("LHip", "RHip"), False)

    needed = ["RShoulder", "LShoulder", "RElbow", "LElbow", "RWrist", "LWrist", "RHip", "LHip", "RKnee", "LKnee",
              "RAnkle", "LAnkle", "Neck", "MidHip"]  # fmt: skip
    lacking = [n for n in needed if not have_out(n)]
    head_points = [n for n in ("Nose", "Head", "HeadTop", "REar", "LEar", "REye", "LEye") if has(n)]
    if not head_points:
        lacking.append("any head point (Nose, Head, ears or eyes)")
    if lacking:
        raise MotionError(f"cannot build the 21-joint layout: the source has no {', '.join(lacking)}")

    def o(name: str) -> np.ndarray:
        return out[:, _J[name]]

    def oc(name: str) -> np.ndarray:
        return out_conf[:, _J[name]]

    torso = float(np.nanmedian(np.linalg.norm(o("Neck") - o("MidHip"), axis=-1)))
    if not np.isfinite(torso) or torso <= 0:
        raise MotionError("cannot build the 21-joint layout: no frame has both the neck and the hips")
    up_world = np.zeros(D)
    up_world[1] = 1.0

    # Toes: a measured foot point first, the shin rule otherwise.
    for side in "RL":
        toe = side + "Toe"
        if have_out(toe):
            continue
        big, small = side + "BigToe", side + "SmallToe"
        if has(big) or has(small):
            pb, cb = get(big) if has(big) else (np.full((T, D), np.nan), np.zeros(T))
            ps, cs = get(small) if has(small) else (np.full((T, D), np.nan), np.zeros(T))
            both = np.isfinite(pb).all(-1) & np.isfinite(ps).all(-1)
            xyz = np.where(both[:, None], (pb + ps) / 2, np.where(np.isfinite(pb), pb, ps))
            c = np.where(both, np.minimum(cb, cs), np.maximum(cb, cs))
            put(toe, xyz, c, False)
            continue
        ankle, knee = o(side + "Ankle"), o(side + "Knee")
        c = np.minimum(oc(side + "Ankle"), oc(side + "Knee"))
        if D == 2:
            xyz = ankle + TOE_SHIN_2D * (ankle - knee)
        else:
            lateral = o("LHip") - o("RHip")
            forward = _unit(np.cross(lateral, up_world))
            forward[:, 1] = 0.0
            forward = _unit(forward)
            xyz = ankle + TOE_SHIN_3D * (ankle - knee) + TOE_FORWARD_3D * torso * forward
            c = np.minimum(c, np.minimum(oc("LHip"), oc("RHip")))
        put(toe, xyz, c, True)

    # Hands: continue the forearm.
    for side in "RL":
        if not have_out(side + "Hand"):
            wrist, elbow = o(side + "Wrist"), o(side + "Elbow")
            put(side + "Hand", wrist + HAND_FOREARM_RATIO * (wrist - elbow),
                np.minimum(oc(side + "Wrist"), oc(side + "Elbow")), True)  # fmt: skip

    # Head: Nose and ears.
    if not (have_out("Nose") and have_out("REar") and have_out("LEar")):
        eyes = has("REye") and has("LEye")
        if has("Head"):
            centre, centre_c = get("Head")
        elif has("REar") and has("LEar"):
            centre, centre_c = mean_of("REar", "LEar")
        elif eyes:
            centre, centre_c = mean_of("REye", "LEye")
        elif has("Nose"):
            centre, centre_c = get("Nose")
        else:
            centre, centre_c = get(head_points[0])
        shoulders = o("LShoulder") - o("RShoulder")
        shoulder_c = np.minimum(oc("LShoulder"), oc("RShoulder"))

        if not have_out("Nose"):
            if D == 3:
                if eyes and has("Head"):
                    eye_mid, eye_c = mean_of("REye", "LEye")
                    forward = _unit(eye_mid - centre)
                    c = np.minimum(centre_c, eye_c)
                else:
                    head_up = _unit(get("Head")[0] - o("Neck")) if has("Head") else np.broadcast_to(up_world, (T, D))
                    forward = _unit(np.cross(shoulders, head_up))
                    c = np.minimum(centre_c, shoulder_c)
                put("Nose", centre + NOSE_FORWARD * torso * forward, c, True)
            else:
                put("Nose", centre, centre_c, True)

        if not (have_out("REar") and have_out("LEar")):
            if has("Head"):
                ear_centre, ear_c = get("Head")
            elif eyes:
                ear_centre, ear_c = mean_of("REye", "LEye")
            elif have_out("Nose"):
                ear_centre, ear_c = o("Nose"), oc("Nose")
            else:
                ear_centre, ear_c = centre, centre_c
            if D == 3:
                if eyes:
                    (pe_r, ce_r), (pe_l, ce_l) = get("REye"), get("LEye")
                    lateral, c = pe_l - pe_r, np.minimum(ear_c, np.minimum(ce_r, ce_l))
                else:
                    lateral, c = shoulders, np.minimum(ear_c, shoulder_c)
                if has("Head"):  # square to the neck, so the ears turn with the head's tilt
                    head_up = _unit(get("Head")[0] - o("Neck"))
                    lateral = lateral - (lateral * head_up).sum(-1, keepdims=True) * head_up
                half = EAR_HALF_SPACING * torso * _unit(lateral)
            else:
                width = float(np.nanmedian(np.linalg.norm(shoulders, axis=-1)))
                half = shoulders * (EAR_HALF_SPACING * torso / width)
                c = np.minimum(ear_c, shoulder_c)
            for side, sign in (("R", -1.0), ("L", 1.0)):
                if not have_out(side + "Ear"):
                    put(side + "Ear", ear_centre + sign * half, c, True)

    return out.astype(np.float32), out_conf.astype(np.float32), estimated


def from_body25(keypoints: np.ndarray, confidence: Optional[np.ndarray] = None):
    """OpenPose BODY_25 ``(T, 25, D)`` -> ``(poses (T, 21, D), confidence (T, 21), estimated (21,))``."""
    return convert(keypoints, BODY25_NAMES, confidence)


def from_coco(keypoints: np.ndarray, n: int = 17, confidence: Optional[np.ndarray] = None):
    """COCO-17 (MS COCO / AIST++ order) or OpenPose COCO-18 ``(T, n, D)`` -> see :func:`convert`."""
    if n not in (17, 18):
        raise ValueError(f"n must be 17 or 18, got {n}")
    return convert(keypoints, COCO17_NAMES if n == 17 else COCO18_NAMES, confidence)
