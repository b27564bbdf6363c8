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


def _offsets(source: np.ndarray, runs: list[tuple[int, int]], fade: int) -> np.ndarray:
    """Per frame, how far a foot point must move (T, 2): inside each contact run onto its pin (the point's mean
    over the run: the correction is as small as it can be at both ends), and across the free frames between
    runs eased from the last run's correction to the next one's (a smoothstep over the whole swing, or a
    fade of ``fade`` frames out of and into each run when the swing is longer than two fades; a swing shorter
    than a fade borrows frames of the runs beside it, so a pin never changes in under ``fade`` frames). A swing is
    where the leg has time to take up the difference: a foot held to its last frame and let go over a few
    frames accelerates there; spread over the swing, it flies as the free foot does."""
    n = len(source)
    off = np.zeros((n, 2))
    if not runs:
        return off
    for a, b in runs:
        off[a:b] = source[a:b].mean(0) - source[a:b]

    def ease(x: np.ndarray) -> np.ndarray:
        return x * x * (3 - 2 * x)

    bounds = [(None, runs[0][0])] + [(runs[k][1], runs[k + 1][0]) for k in range(len(runs) - 1)] + [(runs[-1][1], None)]
    for k, (lo, hi) in enumerate(bounds):  # free frames [lo, hi): after the run ending at lo, before the one starting at hi
        if lo is not None and hi is not None and hi - lo <= 2 * fade:
            # a swing shorter than a fade borrows frames of the runs on either side (at most half of each): the
            # foot never changes its pin in fewer than `fade` frames (a one-frame lift at a join: a jump)
            borrow = max(0, (fade - (hi - lo) + 1) // 2)
            first = max(lo - borrow, runs[k - 1][0] + (runs[k - 1][1] - runs[k - 1][0] + 1) // 2)
            last = min(hi + borrow, runs[k][1] - (runs[k][1] - runs[k][0]) // 2)
            before, after = off[first - 1], off[last]  # (last < n: it lies inside the next run)
            w = ease((np.arange(first, last) - first + 1) / (last - first + 1))[:, None]
            off[first:last] = (1 - w) * before + w * after
            continue
        first, last = (0 if lo is None else lo), (n if hi is None else hi)
        if last <= first:
            continue
        before = off[lo - 1] if lo is not None else None
        after = off[hi] if hi is not None else None
        span = min(fade, last - first)
        if before is not None:
            off[first : first + span] = (1 - ease((np.arange(span) + 1) / (fade + 1)))[:, None] * before
        if after is not None:
            off[last - span : last] = ease((np.arange(span) + 1 + fade - span) / (fade + 1))[:, None] * after
    return off


def lock_feet(world: np.ndarray, contacts: np.ndarray, fade: int = 8, max_drift: float = 0.6, smooth: float = 4.0,
              lengths: np.ndarray | None = None) -> np.ndarray:
    """Hold every planted foot where it stands: (T, 21, 2) with travel, (T, 2) bool -> corrected poses.

    For each run of contact frames the ankle and toe are pinned, all through the run, at their mean
    positions over it; between runs the correction is eased over the free frames (:func:`_offsets`); the
    knee and ankle are placed by two-bone IK (the leg's own bone lengths in each frame). A run whose foot
    drifts more than ``max_drift`` torso from where it landed is released there; where the leg cannot reach
    its pin, the foot is drawn in as far as the leg goes.

    The knee's correction is then smoothed over time (a Gaussian of ``smooth`` frames; the pinned ankle and
    toe stay exact): solved frame by frame, IK on a nearly straight 2D leg flicks the knee. Where the
    smoothed knee would stretch a bone beyond ``MAX_RATIO`` x ``lengths`` (the body's bone lengths (B,);
    default: the move's own in that frame) it is put back on its circles.

    Measured on held-out songs (``benchmarks/evaluate_motion.py``): the pin held from a run's first frame
    and faded over the run's first and last 8 frames made a waltz's feet accelerate 1.8 x real (9.5
    against 5.2 torso/s^2, 7.5 unlocked); pinned at the mean, held through the run and eased over the
    swing, see the README's table.
    """
    from scipy.ndimage import gaussian_filter1d

    source = np.asarray(world, np.float64)
    out = source.copy()
    n = len(out)
    for side, (hip, knee, ankle, toe) in enumerate(LEGS.values()):
        c = contacts[:, side]
        edges = np.flatnonzero(np.diff(np.concatenate([[0], c.astype(np.int8), [0]])))
        runs = []
        for start, stop in zip(edges[::2], edges[1::2]):
            drift = np.linalg.norm(source[start:stop, ankle] - source[start, ankle], axis=-1)
            far = np.flatnonzero(drift >= max_drift)
            stop = start + int(far[0]) if len(far) else stop
            if stop - start >= 2:
                runs.append((int(start), int(stop)))
        if not runs:
            continue
        shift_ankle = _offsets(source[:, ankle], runs, fade)
        shift_toe = _offsets(source[:, toe], runs, fade)
        frames = np.flatnonzero(np.abs(shift_ankle).sum(-1) + np.abs(shift_toe).sum(-1) > 0)
        if not len(frames):
            continue
        l1 = np.linalg.norm(source[frames, knee] - source[frames, hip], axis=-1)
        l2 = np.linalg.norm(source[frames, ankle] - source[frames, knee], axis=-1)
        target = source[frames, ankle] + shift_ankle[frames]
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
        missed = new_ankle - target  # out of reach: the foot comes as far as the leg goes, the toe with it
        correction = np.zeros((n, 3, 2))  # knee, ankle, toe
        correction[frames, 0] = new_knee - source[frames, knee]
        correction[frames, 1] = new_ankle - source[frames, ankle]
        foot = source[frames, toe] + shift_toe[frames] + missed - new_ankle  # the toe's pin, at the foot's own length
        own = np.linalg.norm(source[frames, toe] - source[frames, ankle], axis=-1)
        foot *= (own / np.maximum(np.linalg.norm(foot, axis=-1), 1e-9))[:, None]
        correction[frames, 2] = new_ankle + foot - source[frames, toe]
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
            if over.any():  # there: the knee moved onto the bones' reach from where it is (never to the other side)
                idx = np.flatnonzero(over)
                h, k = out[idx, hip], out[idx, knee].copy()
                leg = out[idx, ankle] - h
                dist = np.linalg.norm(leg, axis=-1)
                pull = np.maximum(dist - 0.999 * (l1[idx] + l2[idx]), 0.0)[:, None] * leg / np.maximum(dist, 1e-9)[:, None]
                out[idx[:, None], [ankle, toe]] -= pull[:, None, :]  # out of reach: the foot comes in
                a_ = out[idx, ankle]
                for _ in range(12):  # alternate projections: the knee no further than each bone allows
                    d = k - h
                    k = h + d * np.minimum(1.0, l1[idx] / np.maximum(np.linalg.norm(d, axis=-1), 1e-9))[:, None]
                    d = k - a_
                    k = a_ + d * np.minimum(1.0, l2[idx] / np.maximum(np.linalg.norm(d, axis=-1), 1e-9))[:, None]
                out[idx, knee] = k
    return out.astype(np.float32)
