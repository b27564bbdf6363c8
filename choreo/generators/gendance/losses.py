"""GenDance's losses beyond the paper's: phase-free motion energy and pose spread, the beat accent.

All take model-space pose sequences flattened to (B, T, 42) (``choreo.constants.POSE_DIM``).
The contrastive loss of the style learner (Eq. 2) lives with it, in ``choreo.style_encoder.network``.
"""

from __future__ import annotations

import torch

from ...constants import NUM_JOINTS


def motion_energy_loss(predicted: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Relative error of each joint's mean speed and mean acceleration over the window.

    predicted, target, mask (B, T+1, 42) model space (frame 0 = the shared initial pose). Phase-free: a
    dance that moves as much as the real one but not in step scores 0, a frozen one scores ~2, so
    uncertainty about timing (which pulls an L1 loss towards a still mean pose) cannot shrink it.
    """
    joint_mask = mask.view(*mask.shape[:2], NUM_JOINTS, 2)[..., 0]  # (B, T+1, 21)
    losses = []
    for order in (1, 2):
        p, t, m = predicted.view(*predicted.shape[:2], NUM_JOINTS, 2), target.view(*target.shape[:2], NUM_JOINTS, 2), joint_mask
        for _ in range(order):
            p, t, m = p[:, 1:] - p[:, :-1], t[:, 1:] - t[:, :-1], m[:, 1:] * m[:, :-1]
        count = m.sum(1).clamp(min=1)
        energy_p = (p.norm(dim=-1) * m).sum(1) / count  # (B, 21)
        energy_t = (t.norm(dim=-1) * m).sum(1) / count
        valid = (m.sum(1) > 0).to(p.dtype)
        losses.append(((energy_p - energy_t).abs() * valid).sum() / (energy_t * valid).sum().clamp(min=1e-6))
    return losses[0] + losses[1]


def pose_spread_loss(predicted: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Relative error of each joint's spread: the RMS distance of its position from its mean over the window.

    predicted, target, mask (B, T+1, 42) model space. Phase-free like :func:`motion_energy_loss`: it asks
    for movement as large as the real dance's, not the same movement; a dance frozen at any pose scores 1.
    """
    joint_mask = mask.view(*mask.shape[:2], NUM_JOINTS, 2)[..., 0:1]  # (B, T+1, 21, 1)
    count = joint_mask.sum(1, keepdim=True).clamp(min=1)
    spreads = []
    for poses in (predicted, target):
        p = poses.view(*poses.shape[:2], NUM_JOINTS, 2)
        centre = (p * joint_mask).sum(1, keepdim=True) / count
        squared = (((p - centre) ** 2).sum(-1, keepdim=True) * joint_mask).sum(1) / count[:, 0]  # (B, 21, 1)
        spreads.append(torch.sqrt(squared[..., 0] + 1e-8))
    valid = (joint_mask.sum(1)[..., 0] > 1).to(predicted.dtype)  # (B, 21)
    return ((spreads[0] - spreads[1]).abs() * valid).sum() / (spreads[1] * valid).sum().clamp(min=1e-6)


def beat_accent_loss(poses: torch.Tensor, beats: torch.Tensor, target: float = 0.0) -> torch.Tensor:
    """Mean joint speed at the music's beat frames relative to the window's mean speed, above ``target``.

    poses (B, T+1, 42) model space (frame 0 = the initial pose, frame t+1 = music frame t); beats (B, T),
    1 at beat frames. The speed at a beat is the mean of the speeds into and out of its frame. About 1 for
    motion that ignores the beat, 0 when every beat is a stop: movement that slows on the beat is what the
    beat-alignment score counts as a dance beat. Each window's ratio counts only above ``target``
    (max(0, ratio - target)), so a clear accent suffices and full stops earn nothing more. Windows
    without beats are left out. Returns a scalar.
    """
    batch, frames = beats.shape
    step = (poses[:, 1:] - poses[:, :-1]).view(batch, frames, -1, 2)
    speed = torch.sqrt((step * step).sum(-1) + 1e-8).mean(-1)  # (B, T): speed into music frame t
    at_beat = 0.5 * (speed[:, :-1] + speed[:, 1:])  # (B, T-1): around music frames 0..T-2
    weights = beats[:, :-1]
    count = weights.sum(1)
    # The window's mean speed is a fixed yardstick (detached): moving faster between the beats, e.g. by
    # shaking the head, must not lower the loss; only slowing down on the beat does.
    ratio = (at_beat * weights).sum(1) / (count.clamp(min=1) * speed.mean(1).detach().clamp(min=1e-4))
    valid = (count > 0).to(ratio.dtype)
    return (torch.relu(ratio - target) * valid).sum() / valid.sum().clamp(min=1)
