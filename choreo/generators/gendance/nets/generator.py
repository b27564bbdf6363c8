"""The autoregressive dance generator (paper section 4.3): a stacked LSTM and an FC to the next pose.

Each step reads [music representation at t, style embedding, previous pose] and writes the pose at t.
The initial pose enters twice: through an FC that sets the LSTM's initial state, and as the first
"previous pose". The state is carried across calls, so a whole song is one continuous dance.

With ``film=True`` (choreo's default model, not the paper's) the style embedding also scales and shifts
the output of every LSTM layer, h' = h * (1 + gamma_l(e)) + beta_l(e), before the next layer and the FC
read it. The FiLM map starts at zero, so training starts from the paper's generator.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


class DanceGenerator(nn.Module):
    def __init__(self, music_dim: int, style_dim: int, pose_dim: int, units: int, layers: int, film: bool = False):
        super().__init__()
        self.units, self.layers, self.film_enabled = units, layers, film
        self.init_state = nn.Linear(pose_dim, 2 * layers * units)  # initial pose -> (h0, c0) of every layer
        input_dim = music_dim + style_dim + pose_dim
        if film:  # one cell per layer: the style modulates what each layer hands to the next
            self.cells = nn.ModuleList(nn.LSTMCell(input_dim if i == 0 else units, units) for i in range(layers))
            self.film = nn.Linear(style_dim, 2 * layers * units)
            nn.init.zeros_(self.film.weight)
            nn.init.zeros_(self.film.bias)
        else:
            self.lstm = nn.LSTM(input_dim, units, num_layers=layers, batch_first=True)
        self.head = nn.Linear(units, pose_dim)  # FC 128 -> 42

    def initial_state(self, init_pose: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """init_pose (B, 42) -> (h0, c0), each (layers, B, units)."""
        batch = init_pose.shape[0]
        state = torch.tanh(self.init_state(init_pose)).view(batch, 2, self.layers, self.units).permute(1, 2, 0, 3)
        return state[0].contiguous(), state[1].contiguous()

    def film_parameters(self, style: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
        """style (B, Ds) -> (scale 1 + gamma, shift beta), each (layers, B, units); None without FiLM."""
        if not self.film_enabled:
            return None
        batch = style.shape[0]
        film = self.film(style).view(batch, 2, self.layers, self.units).permute(1, 2, 0, 3)
        return 1.0 + film[0], film[1]

    def step(self, music_t, style, previous_pose, state, film=None):
        """One frame: music_t (B, Dm), style (B, Ds), previous_pose (B, 42) -> (pose (B, 42), new state).

        ``film`` is ``film_parameters(style)``, computed once per roll-out (recomputed here if None)."""
        x = torch.cat([music_t, style, previous_pose], dim=-1)
        if not self.film_enabled:
            y, state = self.lstm(x.unsqueeze(1), state)
            return self.head(y[:, 0]), state
        scale, shift = film if film is not None else self.film_parameters(style)
        h, c = state
        new_h, new_c = [], []
        for layer, cell in enumerate(self.cells):
            h_l, c_l = cell(x, (h[layer], c[layer]))
            new_h.append(h_l)
            new_c.append(c_l)
            x = h_l * scale[layer] + shift[layer]
        return self.head(x), (torch.stack(new_h), torch.stack(new_c))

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
        film = self.film_parameters(style)
        previous = init_pose
        outputs = []
        steps = music.shape[1]
        for t in range(steps):
            pose, state = self.step(music[:, t], style, previous, state, film)
            outputs.append(pose)
            previous = pose.detach() if detach_feedback else pose
            if target is not None and teacher_forcing > 0:
                use_true = torch.rand(pose.shape[0], 1, generator=generator) < teacher_forcing
                previous = torch.where(use_true.to(pose.device), target[:, t], previous)
        return torch.stack(outputs, dim=1), state


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * np.tanh(0.5 * x) + 0.5


@torch.no_grad()
def rollout_numpy(
    generator: DanceGenerator, music: torch.Tensor, style: torch.Tensor, init_pose: torch.Tensor, state=None
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Inference roll-out of ``generator`` for one dance, in numpy: the same maths as ``forward`` without
    teacher forcing, about 5-10x faster at batch 1 (a torch call costs more than the arithmetic of a step).

    music (T, Dm), style (Ds,), init_pose (42,) network space; ``state`` = (h, c) each (layers, units)
    numpy, or None for ``initial_state(init_pose)``. Returns (poses (T, 42) network space, final state).
    The first layer's input projection of the music and style is one matrix product for the whole song;
    each step then costs a few matrix-vector products.
    """
    as_np = lambda t: t.detach().cpu().numpy().astype(np.float32, copy=False)  # noqa: E731
    music_np, style_np, previous = as_np(music), as_np(style).reshape(-1), as_np(init_pose).reshape(-1)
    music_dim, style_dim = music_np.shape[1], style_np.shape[0]
    if state is None:
        h0, c0 = generator.initial_state(init_pose.reshape(1, -1))
        h, c = as_np(h0)[:, 0].copy(), as_np(c0)[:, 0].copy()
    else:
        h, c = (np.array(s, np.float32) for s in state)
    if generator.film_enabled:
        layers = [(cell.weight_ih, cell.weight_hh, cell.bias_ih, cell.bias_hh) for cell in generator.cells]
        scale, shift = (as_np(p)[:, 0] for p in generator.film_parameters(style.reshape(1, -1)))
    else:
        lstm = generator.lstm
        layers = [tuple(getattr(lstm, f"{n}_l{i}") for n in ("weight_ih", "weight_hh", "bias_ih", "bias_hh")) for i in range(generator.layers)]
        scale = shift = None
    layers = [tuple(as_np(p) for p in weights) for weights in layers]
    w_ih0, w_hh0, b_ih0, b_hh0 = layers[0]
    # Layer 0's gates from music and style for every frame at once: (T, 4U).
    pre = music_np @ w_ih0[:, :music_dim].T + (w_ih0[:, music_dim : music_dim + style_dim] @ style_np + b_ih0 + b_hh0)
    w_prev0 = np.ascontiguousarray(w_ih0[:, music_dim + style_dim :])
    stacked = [(np.ascontiguousarray(np.concatenate([w_ih, w_hh], axis=1)), b_ih + b_hh) for w_ih, w_hh, b_ih, b_hh in layers[1:]]
    head_w, head_b = as_np(generator.head.weight), as_np(generator.head.bias)
    units = generator.units
    out = np.empty((len(music_np), head_w.shape[0]), np.float32)
    for t in range(len(music_np)):
        x = None
        for layer in range(generator.layers):
            if layer == 0:
                gates = pre[t] + w_prev0 @ previous + w_hh0 @ h[0]
            else:
                weight, bias = stacked[layer - 1]
                gates = weight @ np.concatenate([x, h[layer]]) + bias
            sig = _sigmoid(gates)
            c[layer] = sig[units : 2 * units] * c[layer] + sig[:units] * np.tanh(gates[2 * units : 3 * units])
            h[layer] = sig[3 * units :] * np.tanh(c[layer])
            x = h[layer] if scale is None else h[layer] * scale[layer] + shift[layer]
        previous = head_w @ x + head_b
        out[t] = previous
    return out, (h, c)
