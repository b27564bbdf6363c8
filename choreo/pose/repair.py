"""Implausible skeletons out of video poses: bones far longer than the clip's, and collapsed frames.

A 2D pose model now and then draws a skeleton that no body makes: a forearm twice its usual length
(the wrist put on the other dancer's hand, on a shadow), or, in a fast turn or a blurred frame, a small
skeleton over the head and chest while the body is much larger. Filtering such a frame only smears it
over its neighbours (the One Euro filter spreads a two-frame error over five, each still too long), and
the spike repair, which moves joints one at a time, can make a bone implausible where the detector had it
right (:func:`undo_stretching_repairs` takes those repairs back). So :func:`implausible_points` runs after
the swap and spike repairs (a joint thrown off for a frame or two is put back, not lost) and before the
filter, and what it rejects becomes a gap (confidence 0) that the readers interpolate when it is short
(``MAX_GAP_SECONDS``) and fill from the parent joint when it is not.

Everything is measured in torso lengths against the clip itself, with a *local* scale:

* a bone's reference is its median length over the clip (in clip torso lengths: the median
  shoulders-to-hips distance);
* the frame's **size** is the upper quartile, over the bones it has (torso, shoulder and hip widths,
  upper arms, forearms, thighs, shins), of each bone's length over its reference: the length of its
  longer bones. Foreshortening shortens some bones of a real pose (arms pointed at the camera, a side
  view's shoulders), never all of them; a collapsed skeleton has every bone short;
* the **local scale** is the median size over one second either side: a camera zoom or a dancer walking
  up to the camera makes every bone longer together, and that is not a fault of the pose.

A bone is **too long** when, in local torso lengths, it is more than :data:`STRETCH_TORSO` longer than
its reference. In 2D a bone is never longer than its true length; its median is shortened by
foreshortening, so a bone may grow past the median only by the part that foreshortening hides, plus
the detector's noise at both ends. With the proportions of Drillis & Contini (torso neck to hip 0.29 of
the height, upper arm 0.19, forearm 0.15, thigh and shin 0.25: 0.64, 0.50, 0.85, 0.85 torso), a forearm
whose median is 0.37 torso (hiphop-couple.mp4) may reach 0.50, 0.13 torso more; a shin of median 0.69
reaches 0.85, 0.16 more; more where the clip's median torso is itself shortened by bows (every bone
then measures longer in torso lengths) or a leg reaches towards the camera (perspective). In the pack's
videos, real poses checked by eye (legs stretched out on the floor, a leg kicked up) reach 0.42 torso
past the median, and the detector's wrong legs (the hips drawn at the chest) 0.58 and more: 0.5 torso
lies between. The child joint of a bone past it (and the joints hanging from it: a wrist takes its
hand) is rejected.

A frame is **collapsed** when its size is under :data:`COLLAPSED_SIZE` of the local scale (even its
longer bones at two thirds of their usual length: in the pack, the detector's small skeletons over a
dancer's head and chest come out at 0.2-0.62, real poses at 0.68 and more), or when a shoulder or hip is seen with a confidence under
:data:`CORE_MIN_CONFIDENCE` (BlazePose's visibility of a torso joint is 0.94 or more in 99 % of the frames
of every pack video; under 0.7 the model itself does not know where the body is). Its every point is
rejected.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

STRETCH_TORSO = 0.5  # a bone this much (local torso lengths) over its clip median is not a body's
COLLAPSED_SIZE = 0.65  # a frame whose longer bones are this share of their usual length (local scale): collapsed
CORE_MIN_CONFIDENCE = 0.7  # a shoulder or hip seen with less: the model has lost the body in that frame
SCALE_SECONDS = 1.0  # the local scale: median frame size over this long either side
MIN_BONES = 3  # a frame size needs at least this many bones
SIZE_QUANTILE = 75  # the frame size: this percentile of its bones' length ratios (its longer bones)

#: (parent, child) bones whose length is checked; the child (and what hangs from it) is the one rejected.
LIMB_BONES = (("Shoulder", "Elbow"), ("Elbow", "Wrist"), ("Hip", "Knee"), ("Knee", "Ankle"))
#: what hangs from a joint: rejected with it.
_HANGING = {"Elbow": ("Wrist", "Hand"), "Wrist": ("Hand",), "Knee": ("Ankle", "Heel", "Toe"), "Ankle": ("Heel", "Toe")}
_CORE = ("LShoulder", "RShoulder", "LHip", "RHip")


@dataclass
class RepairReport:
    """What :func:`implausible_points` rejected: whole frames, and single (frame, joint) points."""

    collapsed_frames: int
    long_bone_points: int


def _segments(x: np.ndarray, index: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    """(start, end) point arrays ``(T, 2)`` of the bones the frame size is taken over."""
    mid = lambda a, b: (x[:, index[a]] + x[:, index[b]]) / 2  # noqa: E731
    segments = [(mid("LShoulder", "RShoulder"), mid("LHip", "RHip")),
                (x[:, index["LShoulder"]], x[:, index["RShoulder"]]), (x[:, index["LHip"]], x[:, index["RHip"]])]
    for side in "LR":
        for a, b in LIMB_BONES:
            if side + a in index and side + b in index:
                segments.append((x[:, index[side + a]], x[:, index[side + b]]))
    return segments


def _rolling_median(values: np.ndarray, half: int) -> np.ndarray:
    """Median of the finite values within ``half`` frames either side (NaN where there are none)."""
    out = np.full(len(values), np.nan)
    for t in range(len(values)):
        window = values[max(0, t - half): t + half + 1]
        window = window[np.isfinite(window)]
        if len(window):
            out[t] = np.median(window)
    return out


def frame_sizes(x: np.ndarray, names: Sequence[str], fps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``x (T, J, 2)`` (NaN = missing) -> (bone lengths ``(T, B)``, each bone's clip median ``(B,)``, frame
    size ``(T,)``: the :data:`SIZE_QUANTILE` percentile of length / clip median over the frame's bones,
    NaN with fewer than :data:`MIN_BONES`)."""
    index = {n: i for i, n in enumerate(names)}
    lengths = np.stack([np.linalg.norm(b - a, axis=-1) for a, b in _segments(x, index)], axis=1)
    with np.errstate(invalid="ignore"):
        lengths = np.where(lengths > 0, lengths, np.nan)
        reference = np.array([np.nanmedian(c) if np.isfinite(c).any() else np.nan for c in lengths.T])
        ratio = lengths / reference
    enough = np.isfinite(ratio).sum(axis=1) >= MIN_BONES
    size = np.full(len(x), np.nan)
    if enough.any():
        size[enough] = np.nanpercentile(ratio[enough], SIZE_QUANTILE, axis=1)
    return lengths, reference, size


def implausible_points(x: np.ndarray, conf: np.ndarray, names: Sequence[str], fps: float) -> tuple[np.ndarray, RepairReport]:
    """Points of ``x (T, J, 2)`` (torso lengths, NaN = missing) with ``conf (T, J)`` named ``names`` that
    no body draws -> (mask ``(T, J)``, True = reject, and a :class:`RepairReport`). See the module's
    docstring for the rules."""
    index = {n: i for i, n in enumerate(names)}
    reject = np.zeros(x.shape[:2], dtype=bool)
    if any(n not in index for n in _CORE) or len(x) < 3:
        return reject, RepairReport(0, 0)
    seen = np.isfinite(x).all(-1)
    lengths, reference, size = frame_sizes(x, names, fps)
    rolling = _rolling_median(size, int(round(SCALE_SECONDS * fps)))
    rolling = np.where(np.isfinite(rolling), rolling, np.nanmedian(size) if np.isfinite(size).any() else 1.0)
    scale = rolling / (np.nanmedian(size) if np.isfinite(size).any() else 1.0)  # 1 where the body has its usual size
    core = [index[n] for n in _CORE]
    with np.errstate(invalid="ignore"):
        small = size < COLLAPSED_SIZE * rolling
        unsure = (seen[:, core] & (conf[:, core] < CORE_MIN_CONFIDENCE)).any(axis=1)
    collapsed = small | unsure
    reject[collapsed] = True
    long_points = 0
    for side in "LR":
        for a, b in LIMB_BONES:
            if side + a not in index or side + b not in index:
                continue
            pa, pb = x[:, index[side + a]], x[:, index[side + b]]
            local = np.linalg.norm(pb - pa, axis=-1) / scale  # local torso lengths
            median = np.nanmedian(local) if np.isfinite(local).any() else np.nan
            with np.errstate(invalid="ignore"):
                long = (local > median + STRETCH_TORSO) & ~collapsed
            if not long.any():
                continue
            hanging = [index[side + h] for h in _HANGING.get(b, ()) if side + h in index]
            for j in [index[side + b], *hanging]:
                long_points += int((long & seen[:, j] & ~reject[:, j]).sum())
                reject[long, j] = True
    reject &= seen
    return reject, RepairReport(int((collapsed & seen.any(axis=1)).sum()), long_points)


#: bones a spike repair must not stretch: (parent, child) of one side, the parts' names without L/R.
_CHAIN = (("Shoulder", "Elbow"), ("Elbow", "Wrist"), ("Wrist", "Hand"), ("Hip", "Knee"), ("Knee", "Ankle"),
          ("Ankle", "Heel"), ("Ankle", "Toe"))


def undo_stretching_repairs(before: np.ndarray, after: np.ndarray, repaired: list[tuple[int, int]],
                            names: Sequence[str], limit: float) -> int:
    """Undo, IN PLACE on ``after (T, J, 2)`` (torso lengths), the spike repairs (``repaired``: (frame,
    joint) pairs, ``before`` the points as they were) that move a bone touching the repaired joint
    further from its clip median length by more than ``limit`` (torso lengths; smooth.py passes the
    spike size itself: a true spike's repair brings its bones back towards their usual length):
    -> the repairs undone.

    The spike repair puts a joint on the line between the frames around it, one joint at a time. When
    the whole limb moved in that frame (a fast turn), the line is the wrong guess for that joint while
    its neighbour stays where the detector saw it, and the bone between them comes out stretched:
    in ballet-portrait.mp4 a forearm went from 1.25 to 3.7 times its median that way. A repair that
    makes a bone less like the body than the detector had it is not a repair."""
    index = {n: i for i, n in enumerate(names)}
    bones = [(index[s + a], index[s + b]) for s in "LR" for a, b in _CHAIN if s + a in index and s + b in index]
    medians = {}
    for a, b in bones:
        d = np.linalg.norm(before[:, b] - before[:, a], axis=-1)
        medians[(a, b)] = np.nanmedian(d) if np.isfinite(d).any() else np.nan
    undone = 0
    for t, j in repaired:
        for a, b in bones:
            if j not in (a, b):
                continue
            old = abs(np.linalg.norm(before[t, b] - before[t, a]) - medians[(a, b)])
            new = abs(np.linalg.norm(after[t, b] - after[t, a]) - medians[(a, b)])
            if new - old > limit:
                after[t, j] = before[t, j]
                undone += 1
                break
    return undone
