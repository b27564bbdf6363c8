"""The 21-joint choreo skeleton: layout, converters from other joint sets, projection, model space.

A dance is ``poses (T, 21, 2)`` float32 at 30 fps, y UP, joints in the order of :data:`JOINTS`
(the paper's section 3: nose, neck, mid-hip, ears, shoulders, elbows, wrists, hips, knees, hands, ankles;
plus toes). L/R are the dancer's own left and right.

Model space (what the networks see) is the output of :func:`normalize`: every joint minus a 1-second
centred moving average of the MidHip trajectory (the hips keep their sway and bounce, travel across the
floor is removed), divided by the clip's median torso length |Neck - MidHip| (torso ~ 1), y up.
:func:`denormalize` inverts it exactly with the stored :class:`NormParams`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional, Sequence

import numpy as np

from .errors import MotionError

# ------------------------------------------------------------------------------------------------ layout

JOINTS: tuple[str, ...] = (
    "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "MidHip", "RHip", "RKnee",
    "RAnkle", "LHip", "LKnee", "LAnkle", "REar", "LEar", "RHand", "LHand", "RToe", "LToe",
)  # fmt: skip
NUM_JOINTS = 21
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINTS)}
_J = JOINT_INDEX

#: (parent, child) index pairs: the limbs drawn by the renderer and measured by :func:`bone_lengths`.
BONES: tuple[tuple[int, int], ...] = tuple(
    (_J[a], _J[b])
    for a, b in (
        ("Neck", "Nose"), ("Nose", "REar"), ("Nose", "LEar"),
        ("Neck", "RShoulder"), ("RShoulder", "RElbow"), ("RElbow", "RWrist"), ("RWrist", "RHand"),
        ("Neck", "LShoulder"), ("LShoulder", "LElbow"), ("LElbow", "LWrist"), ("LWrist", "LHand"),
        ("Neck", "MidHip"),
        ("MidHip", "RHip"), ("RHip", "RKnee"), ("RKnee", "RAnkle"), ("RAnkle", "RToe"),
        ("MidHip", "LHip"), ("LHip", "LKnee"), ("LKnee", "LAnkle"), ("LAnkle", "LToe"),
    )
)  # fmt: skip


def _swap_side(name: str) -> str:
    return {"R": "L", "L": "R"}[name[0]] + name[1:] if name[0] in "RL" else name


#: Index permutation that swaps every left joint with its right twin (``poses[:, MIRROR]``).
MIRROR: tuple[int, ...] = tuple(_J[_swap_side(name)] for name in JOINTS)
LEFT: frozenset[int] = frozenset(i for i, n in enumerate(JOINTS) if n[0] == "L")
RIGHT: frozenset[int] = frozenset(i for i, n in enumerate(JOINTS) if n[0] == "R")
CENTER: frozenset[int] = frozenset(i for i, n in enumerate(JOINTS) if n[0] not in "LR")

#: Joints a frame needs to count as present (a clip lacking them in most frames is rejected).
CORE_JOINTS: tuple[int, ...] = tuple(_J[n] for n in ("Neck", "MidHip", "RShoulder", "LShoulder", "RHip", "LHip"))

# Kinematic tree rooted at MidHip (used to fill long gaps relative to the parent joint).
_PARENT: dict[int, int] = {}
for _p, _c in BONES:
    if (_p, _c) == (_J["Neck"], _J["MidHip"]):
        _PARENT[_J["Neck"]] = _J["MidHip"]
    else:
        _PARENT[_c] = _p
_ROOT_FIRST: tuple[int, ...] = (_J["MidHip"], _J["Neck"]) + tuple(
    c for p, c in BONES if (p, c) != (_J["Neck"], _J["MidHip"])
)

# ----------------------------------------------------------------------------------- source joint sets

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
STANDARD_TORSO = 0.5  # metres: the torso length denormalize(x, None) gives
STANDARD_ROOT_HEIGHT = 0.9  # metres: where denormalize(x, None) puts the hips (feet near y = 0)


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


# ------------------------------------------------------------------------------------- geometry helpers


def project(joints3d: np.ndarray, yaw_deg: float = 0.0) -> np.ndarray:
    """Orthographic front view of 3D joints ``(T, 21, 3)`` -> ``(T, 21, 2)`` float32, y up.

    The pack's 3D convention: +y up, the dancer initially faces +z, towards the camera, so the image x
    is the world x (the dancer's left appears on the right, as in a video of someone facing you).
    ``yaw_deg`` first turns the whole dance about the vertical axis through the mean MidHip position
    (positive: the dancer turns towards +x, i.e. to their left); training uses it for augmentation.
    """
    j = np.asarray(joints3d, dtype=np.float64)
    if j.ndim != 3 or j.shape[1:] != (NUM_JOINTS, 3):
        raise MotionError(f"project() expects (T, 21, 3) joints, got shape {j.shape}")
    x, y, z = j[..., 0], j[..., 1], j[..., 2]
    if yaw_deg:
        root = j[:, _J["MidHip"]]
        finite = np.isfinite(root).all(-1)
        ax, az = (np.mean(root[finite, 0]), np.mean(root[finite, 2])) if finite.any() else (0.0, 0.0)
        a = np.deg2rad(yaw_deg)
        x = np.cos(a) * (x - ax) + np.sin(a) * (z - az) + ax
    return np.stack([x, y], axis=-1).astype(np.float32)


def mirror(poses: np.ndarray, axis: Optional[float] = None) -> np.ndarray:
    """Swap left and right and reflect x about ``axis``: ``(T, 21, D)`` -> same shape.

    ``axis`` None: the clip's mean MidHip x, one constant for the clip, so travel across the floor is
    mirrored too; 0 in model space (x negated; also right for velocities). Confidences follow with
    ``confidence[:, MIRROR]``. ``mirror(mirror(p)) == p``.
    """
    p = np.asarray(poses)
    if p.ndim != 3 or p.shape[1] != NUM_JOINTS:
        raise MotionError(f"mirror() expects (T, 21, D) poses, got shape {p.shape}")
    if axis is None:
        root_x = p[:, _J["MidHip"], 0]
        axis = float(np.nanmean(root_x)) if np.isfinite(root_x).any() else 0.0
    out = p[:, list(MIRROR)].copy()
    out[..., 0] = 2 * axis - out[..., 0]
    return out


def bone_lengths(poses: np.ndarray) -> np.ndarray:
    """Length of every bone of :data:`BONES` in every frame: ``(T, 21, D)`` -> ``(T, len(BONES))``."""
    p = np.asarray(poses, dtype=np.float64)
    parents = [a for a, _ in BONES]
    children = [b for _, b in BONES]
    return np.linalg.norm(p[:, children] - p[:, parents], axis=-1)


def torso_length(poses: np.ndarray) -> float:
    """Median |Neck - MidHip| over the frames where both are known (NaN if none)."""
    p = np.asarray(poses, dtype=np.float64)
    d = np.linalg.norm(p[:, _J["Neck"]] - p[:, _J["MidHip"]], axis=-1)
    return float(np.nanmedian(d)) if np.isfinite(d).any() else float("nan")


# ------------------------------------------------------------------------------------------ model space


@dataclass
class NormParams:
    """What :func:`normalize` removed, so :func:`denormalize` can put it back."""

    scale: float  # median torso length |Neck - MidHip| of the clip, in source units
    root_trajectory: np.ndarray  # (T, D) the 1-second centred moving average of MidHip, in source units

    def to_dict(self) -> dict:
        return {"scale": float(self.scale), "root_trajectory": np.asarray(self.root_trajectory, dtype=np.float32)}

    @classmethod
    def from_dict(cls, d: Mapping) -> "NormParams":
        root = np.asarray(d["root_trajectory"], dtype=np.float32)
        if root.ndim != 2:
            raise MotionError(f"norm params: root_trajectory must be (T, D), got shape {root.shape}")
        return cls(scale=float(np.asarray(d["scale"])), root_trajectory=root)


def _moving_average(x: np.ndarray, half: int) -> np.ndarray:
    """NaN-aware centred moving average over ``2*half+1`` frames (truncated at the ends): (T, D) -> (T, D).

    Frames with no valid sample in their window are filled by linear interpolation between neighbours.
    """
    T = len(x)
    valid = np.isfinite(x).all(-1)
    if not valid.any():
        raise MotionError("cannot normalise: the hips (MidHip) are missing in every frame")
    xs = np.where(valid[:, None], x, 0.0)
    cs = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(xs, axis=0)])
    cn = np.concatenate([[0], np.cumsum(valid)])
    t = np.arange(T)
    lo, hi = np.clip(t - half, 0, T), np.clip(t + half + 1, 0, T)
    n = cn[hi] - cn[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        avg = (cs[hi] - cs[lo]) / n[:, None]
    ok = n > 0
    if not ok.all():
        for d in range(x.shape[1]):
            avg[:, d] = np.interp(t, t[ok], avg[ok, d])
    return avg


def normalize(poses: np.ndarray, fps: float = 30.0) -> tuple[np.ndarray, NormParams]:
    """Source-unit poses ``(T, 21, D)`` (y up) -> model space ``(T, 21, D)`` float32 and the NormParams.

    ``normed = (poses - root[:, None]) / scale`` with ``root`` the centred moving average of the MidHip
    trajectory over 1 second (``round(fps)`` frames, odd; truncated at the clip's ends) and ``scale`` the
    median torso length |Neck - MidHip|. NaN joints stay NaN.
    """
    p = np.asarray(poses, dtype=np.float64)
    if p.ndim != 3 or p.shape[1] != NUM_JOINTS or len(p) == 0:
        raise MotionError(f"normalize() expects (T, 21, D) poses with T > 0, got shape {p.shape}")
    scale = torso_length(p)
    if not np.isfinite(scale) or scale <= 1e-9:
        raise MotionError("cannot normalise: no frame has both the neck and the hips")
    half = max(0, int(round(fps)) // 2)
    root = _moving_average(p[:, _J["MidHip"]], half)
    normed = (p - root[:, None, :]) / scale
    return normed.astype(np.float32), NormParams(scale=scale, root_trajectory=root.astype(np.float32))


def denormalize(normed: np.ndarray, params: Optional[NormParams] = None) -> np.ndarray:
    """Model space ``(T, 21, D)`` -> source units ``(T, 21, D)`` float32 (inverse of :func:`normalize`).

    Without ``params`` (a generated dance) the dance is placed at a standard size: torso 0.5 m,
    hips at x = 0, y = 0.9 m (feet near the floor), in metres.
    """
    x = np.asarray(normed, dtype=np.float64)
    if x.ndim != 3 or x.shape[1] != NUM_JOINTS:
        raise MotionError(f"denormalize() expects (T, 21, D) poses, got shape {x.shape}")
    if params is None:
        root = np.zeros((len(x), x.shape[2]))
        root[:, 1] = STANDARD_ROOT_HEIGHT
        scale = STANDARD_TORSO
    else:
        root = np.asarray(params.root_trajectory, dtype=np.float64)
        scale = float(params.scale)
        if root.shape != (len(x), x.shape[2]):
            raise MotionError(f"norm params are for {root.shape[0]} frames of {root.shape[1]}D, the poses have {x.shape[0]} of {x.shape[2]}D")
    return (x * scale + root[:, None, :]).astype(np.float32)


# ------------------------------------------------------------------------------------- gaps and resampling


def _missing(poses: np.ndarray, confidence: Optional[np.ndarray]) -> np.ndarray:
    miss = ~np.isfinite(poses).all(-1)
    if confidence is not None:
        miss |= ~(np.asarray(confidence) > 0)
    return miss


def interpolate_gaps(
    poses: np.ndarray, confidence: np.ndarray, max_gap_frames: int = 15
) -> tuple[np.ndarray, np.ndarray]:
    """Fill short gaps of missing joints (NaN or confidence 0) by linear interpolation in time.

    ``poses (T, J, D)``, ``confidence (T, J)`` -> the same shapes. Only gaps of at most
    ``max_gap_frames`` frames with a known frame on both sides are filled; longer gaps and gaps at the
    start or end stay NaN. Filled frames keep confidence 0 ("not measured"), so calling it twice
    changes nothing more.
    """
    p = np.array(poses, dtype=np.float32, copy=True)
    c = np.array(confidence, dtype=np.float32, copy=True)
    T = len(p)
    miss = _missing(p, c)
    p[miss] = np.nan
    c[miss] = 0.0
    t = np.arange(T)
    for j in range(p.shape[1]):
        m = miss[:, j]
        if not m.any() or m.all():
            continue
        prev_valid = np.maximum.accumulate(np.where(~m, t, -1))
        next_valid = np.minimum.accumulate(np.where(~m, t, T)[::-1])[::-1]
        fill = m & (prev_valid >= 0) & (next_valid < T) & (next_valid - prev_valid - 1 <= max_gap_frames)
        if fill.any():
            for d in range(p.shape[2]):
                p[fill, j, d] = np.interp(t[fill], t[~m], p[~m, j, d])
    return p, c


def fill_missing(poses: np.ndarray, confidence: Optional[np.ndarray] = None) -> np.ndarray:
    """Fill every remaining missing joint so a clip is finite: ``(T, 21, D)`` -> ``(T, 21, D)`` float32.

    For long gaps: the joint's offset from its parent joint (MidHip -> Neck -> head/arms, MidHip ->
    legs) is interpolated linearly across the gap, or held from the nearest known frame at the clip's
    ends, so a missing hand stays attached to its wrist. MidHip itself is interpolated absolutely.
    A joint missing in every frame raises MotionError. Confidences are not changed (keep them 0 there).
    """
    p = np.array(poses, dtype=np.float64, copy=True)
    miss = _missing(p, confidence)
    p[miss] = np.nan
    t = np.arange(len(p))
    for j in _ROOT_FIRST:
        m = miss[:, j]
        if not m.any():
            continue
        if m.all():
            raise MotionError(f"joint {JOINTS[j]} is missing in every frame")
        parent = _PARENT.get(j)
        base = p[:, parent] if parent is not None else np.zeros_like(p[:, j])
        offset = p[:, j] - base
        ok = np.isfinite(offset).all(-1)
        if not ok.any():
            raise MotionError(f"joint {JOINTS[j]} is never known together with {JOINTS[parent]}")
        for d in range(p.shape[2]):
            filled = np.interp(t, t[ok], offset[ok, d])
            p[m, j, d] = base[m, d] + filled[m]
    return p.astype(np.float32)


def resample(poses: np.ndarray, fps_in: float, fps_out: float = 30.0) -> np.ndarray:
    """Linear resampling in time of any ``(T, ...)`` array from ``fps_in`` to ``fps_out``.

    Output frame k is at time k / fps_out; the output covers the input's duration (T-1)/fps_in:
    ``floor((T-1) * fps_out / fps_in) + 1`` frames. A NaN neighbour makes the output NaN (unless the
    output time falls exactly on a known frame). Downsampling picks/blends neighbours without a
    low-pass filter (fine for motion, which is smooth at these rates).
    """
    x = np.asarray(poses)
    if fps_in <= 0 or fps_out <= 0 or not np.isfinite(fps_in) or not np.isfinite(fps_out):
        raise MotionError(f"frame rates must be positive, got {fps_in} -> {fps_out}")
    if abs(fps_in - fps_out) < 1e-9 or len(x) < 2:
        return x.copy()
    T = len(x)
    n_out = int(np.floor((T - 1) * fps_out / fps_in + 1e-6)) + 1
    pos = np.arange(n_out) * (fps_in / fps_out)
    i0 = np.clip(np.floor(pos + 1e-9).astype(int), 0, T - 1)
    i1 = np.minimum(i0 + 1, T - 1)
    w = np.clip(pos - i0, 0.0, 1.0).reshape((-1,) + (1,) * (x.ndim - 1))
    a, b = x[i0].astype(np.float64), x[i1].astype(np.float64)
    out = np.where(w < 1e-9, a, (1 - w) * a + w * b)
    return out.astype(x.dtype if np.issubdtype(x.dtype, np.floating) else np.float64)
