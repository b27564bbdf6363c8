"""The 21-joint layout: joint names and order, the bones, the left/right mirror map, the core joints.

A dance is ``poses (T, 21, 2)`` float32 at 30 fps, y UP, joints in the order of :data:`JOINTS`
(the paper's section 3: nose, neck, mid-hip, ears, shoulders, elbows, wrists, hips, knees, hands, ankles;
plus toes). L/R are the dancer's own left and right.
"""

from __future__ import annotations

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
