"""The autoregressive dance generator (paper section 4.3): a stacked LSTM and an FC to the next pose.

Each step reads [music representation at t, style embedding, previous pose] and writes the pose at t.
The initial pose enters twice: through an FC that sets the LSTM's initial state, and as the first
"previous pose". The state is carried across calls, so a whole song is one continuous dance.
"""

from __future__ import annotations

import torch
from torch import nn


class DanceGenerator(nn.Module):
    def __init__(self, music_dim: int, style_dim: int, pose_dim: int, units: int, layers: int):
        super().__init__()
        self.units, self.layers = units, layers
        self.init_state = nn.Linear(pose_dim, 2 * layers * units)  # initial pose -> (h0, c0) of every layer
        self.lstm = nn.LSTM(music_dim + style_dim + pose_dim, units, num_layers=layers, batch_first=True)
        self.head = nn.Linear(units, pose_dim)  # FC 128 -> 42

    def initial_state(self, init_pose: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """init_pose (B, 42) -> (h0, c0), each (layers, B, units)."""
        batch = init_pose.shape[0]
        state = torch.tanh(self.init_state(init_pose)).view(batch, 2, self.layers, self.units).permute(1, 2, 0, 3)
        return state[0].contiguous(), state[1].contiguous()

    def step(self, music_t, style, previous_pose, state):
        """One frame: music_t (B, Dm), style (B, Ds), previous_pose (B, 42) -> (pose (B, 42), new state)."""
        x = torch.cat([music_t, style, previous_pose], dim=-1).unsqueeze(1)
        y, state = self.lstm(x, state)
        return self.head(y[:, 0]), state

    def forward(
        self,
        music: torch.Tensor,
        style: torch.Tensor,
        init_pose: torch.Tensor,
        target: torch.Tensor | None = None,
        teacher_forcing: float = 0.0,
        detach_feedback: bool = False,
        generator: torch.Generator | None = None,
        state=None,
    ):
        """Roll out T frames.

        music (B, T, Dm), style (B, Ds), init_pose (B, 42) = the pose just before frame 0.
        target (B, T, 42) with ``teacher_forcing`` p: at each step, per sample, the true previous pose is fed
        with probability p (scheduled sampling), otherwise the model's own prediction (free-running).
        Returns (poses (B, T, 42), final state) so a caller can continue a long song.
        """
        if state is None:
            state = self.initial_state(init_pose)
        previous = init_pose
        outputs = []
        steps = music.shape[1]
        for t in range(steps):
            pose, state = self.step(music[:, t], style, previous, state)
            outputs.append(pose)
            previous = pose.detach() if detach_feedback else pose
            if target is not None and teacher_forcing > 0:
                use_true = torch.rand(pose.shape[0], 1, generator=generator) < teacher_forcing
                previous = torch.where(use_true.to(pose.device), target[:, t], previous)
        return torch.stack(outputs, dim=1), state
