"""One body for every move: bones as angles, a shared skeleton, joins that turn limbs instead of morphing
joints, and feet that hold.

A pose (21, 2) is written as the MidHip position, and for every bone of a tree rooted at MidHip its
direction (an angle) and its length relative to that bone's length in the shared skeleton (a front-view
projection foreshortens a bone: a forearm pointing at the camera is short; that ratio is kept, clipped to
at most 1.05). :func:`pose_from_angles` rebuilds joints by forward kinematics from the shared skeleton's
lengths, so every bank clip, whatever its dancer's proportions, is danced by one body
(:func:`retarget`), and a join can never change a bone's length by itself.

Joins are inertialised (Bollo, GDC 2016; Holden's "dead blending"): the new move starts exactly where
the last one left off, position and velocity, and the difference decays like a critically damped spring
in angle space over ~0.15 s. Limbs turn into the new move; they do not slide through each other.

Feet (:func:`foot_contacts`, :func:`lock_feet`): a foot planted in the source (low, nearly still with
the dancer's travel) is held where it landed in the output by a two-bone IK on the leg (Kovar, Schreiner &
Gleicher, "Footskate cleanup", SCA 2002), faded in and out over a few frames.
"""

from __future__ import annotations

import numpy as np

from ...constants import FPS
from ...skeleton.layout import BONES, JOINT_INDEX, MIRROR

_J = JOINT_INDEX
ROOT = _J["MidHip"]


def _tree() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(parent, child, bone index into BONES) of every bone, ordered so that a parent is placed first."""
    order, placed = [], {ROOT}
    remaining = list(enumerate(BONES))
    while remaining:
        progressed = False
        for item in list(remaining):
            b, (u, v) = item
            if u in placed or v in placed:
                parent, child = (u, v) if u in placed else (v, u)
                order.append((parent, child, b))
                placed.add(child)
                remaining.remove(item)
                progressed = True
        if not progressed:  # pragma: no cover - BONES is one tree
            raise RuntimeError("the skeleton's bones do not form one tree")
    parent, child, index = (np.array(x, np.int64) for x in zip(*order))
    return parent, child, index


PARENT, CHILD, BONE = _tree()
N_BONES = len(PARENT)
MIRROR_BONE = np.array([int(np.flatnonzero((PARENT == MIRROR[p]) & (CHILD == MIRROR[c]))[0]) for p, c in zip(PARENT, CHILD)])
MAX_RATIO = 1.05
LEGS = {"R": (_J["RHip"], _J["RKnee"], _J["RAnkle"], _J["RToe"]), "L": (_J["LHip"], _J["LKnee"], _J["LAnkle"], _J["LToe"])}


def frames_at(frames: np.ndarray, seconds, weight_dtype=np.float64) -> np.ndarray:
    """Frames (T, ...) of a clip (at FPS) at times (s), linearly interpolated (clamped to the clip): (N, ...)."""
    position = np.clip(np.asarray(seconds, np.float64) * FPS, 0, len(frames) - 1)
    low = np.floor(position).astype(np.int64)
    high = np.minimum(low + 1, len(frames) - 1)
    weight = (position - low).reshape(-1, *([1] * (frames.ndim - 1))).astype(weight_dtype)
    return frames[low] * (1 - weight) + frames[high] * weight


def bone_vectors(poses: np.ndarray) -> np.ndarray:
    """(T, 21, 2) -> (T, B, 2) child minus parent, in :data:`PARENT`/:data:`CHILD` order."""
    return poses[:, CHILD] - poses[:, PARENT]


def reference_lengths(poses: np.ndarray, quantile: float = 0.9) -> np.ndarray:
    """A clip's own bone lengths (B,): a high quantile of each projected length (projection only shortens)."""
    lengths = np.linalg.norm(bone_vectors(np.asarray(poses, np.float64)), axis=-1)
    return np.maximum(np.nanquantile(lengths, quantile, axis=0), 1e-6)


def to_angles(poses: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T, 21, 2) -> (root (T, 2), angles (T, B), ratios (T, B)): bone directions and lengths over ``reference``."""
    p = np.asarray(poses, np.float64)
    vectors = bone_vectors(p)
    angles = np.unwrap(np.arctan2(vectors[..., 1], vectors[..., 0]), axis=0)
    ratios = np.minimum(np.linalg.norm(vectors, axis=-1) / reference, MAX_RATIO)
    return p[:, ROOT].copy(), angles, ratios


def pose_from_angles(root: np.ndarray, angles: np.ndarray, ratios: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Forward kinematics: (T, 2), (T, B), (T, B), skeleton lengths (B,) -> poses (T, 21, 2) float32."""
    out = np.zeros((len(root), len(JOINT_INDEX), 2))
    out[:, ROOT] = root
    vectors = (ratios * lengths)[..., None] * np.stack([np.cos(angles), np.sin(angles)], -1)
    for k in range(N_BONES):
        out[:, CHILD[k]] = out[:, PARENT[k]] + vectors[:, k]
    return out.astype(np.float32)


def retarget(poses: np.ndarray, lengths: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
    """A clip (T, 21, 2) danced by the skeleton of ``lengths`` (B,): same root, bone directions and
    foreshortening, the shared body's bone lengths."""
    reference = reference_lengths(poses) if reference is None else reference
    root, angles, ratios = to_angles(poses, reference)
    return pose_from_angles(root, angles, ratios, lengths)


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def inertialize(previous: np.ndarray, piece: np.ndarray, lengths: np.ndarray, halflife: float = 0.1, fps: float = 30.0) -> np.ndarray:
    """``piece`` (L, 21, 2) joined to the dance so far: ``previous`` its last two poses (2, 21, 2).

    The piece is moved so that it continues the last pose with its velocity (one step further), and that
    offset (root position, bone angles and foreshortening ratios, and their velocities) decays as a
    critically damped spring with ``halflife`` seconds. Bones keep the skeleton's ``lengths``."""
    reference = lengths
    r0, a0, q0 = to_angles(previous, reference)
    r1, a1, q1 = to_angles(piece, reference)
    # the pose one step after the last one, and the velocity there
    target_r, target_a, target_q = 2 * r0[1] - r0[0], a0[1] + _wrap(a0[1] - a0[0]), 2 * q0[1] - q0[0]
    v_r, v_a, v_q = r0[1] - r0[0], _wrap(a0[1] - a0[0]), q0[1] - q0[0]
    if len(piece) >= 2:
        w_r, w_a, w_q = r1[1] - r1[0], _wrap(a1[1] - a1[0]), q1[1] - q1[0]
    else:
        w_r, w_a, w_q = np.zeros_like(v_r), np.zeros_like(v_a), np.zeros_like(v_q)
    y = 4 * np.log(2) / max(halflife * fps, 1e-6) / 2  # critical damping: x(t) = (x0 + (v0 + y x0) t) e^-yt
    t = np.arange(len(piece))[:, None]
    decay = np.exp(-y * t)

    def spring(x0, v0):
        return (x0[None] + (v0[None] + y * x0[None]) * t) * decay

    root = r1 + spring(target_r - r1[0], v_r - w_r)
    angles = a1 + spring(_wrap(target_a - a1[0]), v_a - w_a)
    ratios = np.clip(q1 + spring(target_q - q1[0], v_q - w_q), 0.05, MAX_RATIO)
    return pose_from_angles(root, angles, ratios, lengths)


# ------------------------------------------------------------------------------------------------ feet
def foot_contacts(world: np.ndarray, fps: float = 30.0, speed: float = 0.5, height: float = 0.12) -> np.ndarray:
    """(T, 21, 2) poses WITH the dancer's travel (torso units, y up) -> (T, 2) bool: right, left foot planted.

    A foot is planted where its ankle or toe is within ``height`` torso of the floor (the lowest ankle or
    toe of the surrounding second: model space has no fixed floor) and the foot moves slower than
    ``speed`` torso/s."""
    p = np.asarray(world, np.float64)
    out = np.zeros((len(p), 2), bool)
    if len(p) < 3:
        return out
    half = int(fps // 2)
    feet = [j for leg in LEGS.values() for j in leg[2:]]
    lowest = p[:, feet, 1].min(1)
    floor = np.array([lowest[max(0, t - half) : t + half + 1].min() for t in range(len(p))])
    for side, (_, _, ankle, toe) in enumerate(LEGS.values()):
        v = np.linalg.norm(np.gradient(p[:, [ankle, toe]], axis=0) * fps, axis=-1).min(-1)
        low = np.minimum(p[:, ankle, 1], p[:, toe, 1]) - floor <= height
        out[:, side] = low & (v < speed)
    return out


def _two_bone_ik(hip: np.ndarray, target: np.ndarray, side, l1: np.ndarray, l2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Knee and ankle (N, 2) reaching ``target`` from ``hip`` with thigh ``l1`` and shin ``l2`` (N,), the knee
    bent to ``side`` (N,) or one side for all (+1: counter-clockwise of hip -> ankle); out of reach, the leg
    points at the target, straight."""
    d = target - hip
    dist = np.linalg.norm(d, axis=-1)
    reach = np.clip(dist, np.abs(l1 - l2) + 1e-6, (l1 + l2) * 0.999)
    unit = d / np.maximum(dist, 1e-9)[:, None]
    along = (l1**2 - l2**2 + reach**2) / (2 * reach)
    h = np.sqrt(np.maximum(l1**2 - along**2, 0.0))
    normal = np.stack([-unit[:, 1], unit[:, 0]], -1)
    knee = hip + unit * along[:, None] + normal * (h * side)[:, None]
    ankle = hip + unit * reach[:, None]
    return knee, ankle


def lock_feet(world: np.ndarray, contacts: np.ndarray, fade: int = 8, max_drift: float = 0.6, smooth: float = 4.0, ease: bool = True,
              lengths: np.ndarray | None = None) -> np.ndarray:
    """Hold every planted foot where it landed: (T, 21, 2) with travel, (T, 2) bool -> corrected poses.

    For each run of contact frames the ankle and toe are pinned at their positions in the run's first frame, the
    knee and ankle placed by two-bone IK (the leg's own bone lengths in that frame), the toe moved with
    the ankle; the correction fades in and out over ``fade`` frames. A run whose foot would have to
    stretch the leg beyond reach or drift more than ``max_drift`` torso is released where it does.

    The knee's correction is then smoothed over time (a Gaussian of ``smooth`` frames; the pinned ankle
    and toe stay exact), and the pin eases in and out (``ease``: a cosine, not a straight ramp). Solved
    frame by frame, IK on a nearly straight 2D leg flicks the knee: that doubled the knee's acceleration
    in waltz and rumba (9.3 and 24.5 torso/s^2, against 5.7 and 10.1 unlocked, 3.6 and 5.2 real) and
    made the two-sample test tell them apart more easily. Smoothed, the knee is as calm as unlocked (5.8
    and 10.6) and the planted foot still holds (rumba 9.0 cm/s against 17.0 unlocked; its real 3D clips
    10.7). Where the smoothed knee would stretch a bone beyond ``MAX_RATIO`` x ``lengths`` (the body's
    bone lengths (B,); default: the move's own in that frame) it is put back on its circles.
    """
    from scipy.ndimage import gaussian_filter1d

    source = np.asarray(world, np.float64)
    out = source.copy()
    n = len(out)
    for side, (hip, knee, ankle, toe) in enumerate(LEGS.values()):
        c = contacts[:, side]
        edges = np.flatnonzero(np.diff(np.concatenate([[0], c.astype(np.int8), [0]])))
        correction = np.zeros((n, 3, 2))  # knee, ankle, toe
        for start, stop in zip(edges[::2], edges[1::2]):
            if stop - start < 2:
                continue
            pin, toe_pin = source[start, ankle].copy(), source[start, toe].copy()
            frames = np.arange(start, stop)
            drift = np.linalg.norm(source[frames, ankle] - pin, axis=-1)
            reachable = drift < max_drift  # beyond the leg's reach the leg points at the pin, straight
            if not reachable.all():
                stop = start + int(np.argmin(reachable))
                if stop - start < 2:
                    continue
                frames = frames[: stop - start]
            l1 = np.linalg.norm(source[frames, knee] - source[frames, hip], axis=-1)
            l2 = np.linalg.norm(source[frames, ankle] - source[frames, knee], axis=-1)
            # weight 1 inside the run, fading over `fade` frames at both ends (into the free motion)
            weight = np.ones(len(frames))
            ramp = min(fade, len(frames) // 2)
            if ramp:
                edge = (np.arange(ramp) + 1) / (ramp + 1)
                if start > 0:
                    weight[:ramp] = np.minimum(weight[:ramp], edge)
                if stop < n:
                    weight[-ramp:] = np.minimum(weight[-ramp:], edge[::-1])
            if ease:
                weight = 0.5 - 0.5 * np.cos(np.pi * weight)
            target = source[frames, ankle] + weight[:, None] * (pin - source[frames, ankle])
            # the knee bends the way it bends in the move, frame by frame; where the leg is nearly straight
            # (no clear side) it keeps the side it had
            thigh, leg = source[frames, knee] - source[frames, hip], source[frames, ankle] - source[frames, hip]
            bend = leg[:, 0] * thigh[:, 1] - leg[:, 1] * thigh[:, 0]
            bent = np.sign(bend)
            bent[np.abs(bend) < 0.02 * (l1 * l2)] = 0
            known = np.flatnonzero(bent)
            bent = bent[known[np.clip(np.searchsorted(known, np.arange(len(bent)), "right") - 1, 0, None)]] if len(known) else np.ones(len(bent))
            bent[bent == 0] = 1.0
            new_knee, new_ankle = _two_bone_ik(source[frames, hip], target, bent, l1, l2)
            shift = new_ankle - source[frames, ankle]
            new_toe = source[frames, toe] + shift  # the foot comes along, then its toe holds where it was planted too
            new_toe += weight[:, None] * (toe_pin + (new_ankle - pin) - new_toe)
            correction[frames, 0] = new_knee - source[frames, knee]
            correction[frames, 1] = shift
            correction[frames, 2] = new_toe - source[frames, toe]
        if smooth > 0 and n > 1:
            correction[:, 0] = gaussian_filter1d(correction[:, 0], smooth, axis=0, mode="nearest")
        out[:, [knee, ankle, toe]] += correction
        if smooth > 0:  # a smoothed knee is a little off its circles: never longer bones than the body's
            bones = [int(np.flatnonzero((PARENT == a) & (CHILD == b))[0]) for a, b in ((hip, knee), (knee, ankle))]
            if lengths is not None:
                l1, l2 = (np.full(n, MAX_RATIO * lengths[b]) for b in bones)
            else:
                l1 = np.linalg.norm(source[:, knee] - source[:, hip], axis=-1)
                l2 = np.linalg.norm(source[:, ankle] - source[:, knee], axis=-1)
            thigh, shin = out[:, knee] - out[:, hip], out[:, knee] - out[:, ankle]
            over = (np.linalg.norm(thigh, axis=-1) > l1 * 1.002) | (np.linalg.norm(shin, axis=-1) > l2 * 1.002)
            if over.any():  # there: the knee on its circles, on the side the smoothed knee is
                l1 = np.minimum(l1[over], np.linalg.norm(thigh[over], axis=-1))
                l2 = np.minimum(l2[over], np.linalg.norm(shin[over], axis=-1))
                leg = out[over, ankle] - out[over, hip]
                bent = np.sign(leg[:, 0] * thigh[over, 1] - leg[:, 1] * thigh[over, 0])
                bent[bent == 0] = 1.0
                out[over, knee] = _two_bone_ik(out[over, hip], out[over, ankle], bent, l1, l2)[0]
    return out.astype(np.float32)
