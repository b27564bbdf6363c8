"""The music encoder (paper section 4.3): transformer layers over the per-frame music input.

Two choices the paper leaves open, made so that a song of any length encodes the same way as a 4-second
training window:
- Local (banded) attention: each frame attends to +-``band`` frames per layer, so the receptive field is
  ``layers * band`` frames each side and memory is bounded.
- Positions as a learned relative bias per head and offset (-band..band) added to the attention logits,
  instead of absolute sinusoidal positions: a 5-minute song never asks for a position the model did not
  see in training, and the encoder is translation-invariant, which makes chunked encoding exact.
Long inputs are encoded in chunks with ``layers * band`` frames of context each side, which gives the same
output as one pass over the whole input (tests check this) with memory linear in the length.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F


class LocalSelfAttention(nn.Module):
    def __init__(self, dim: int, heads: int, band: int, dropout: float):
        super().__init__()
        self.heads, self.band, self.dropout = heads, band, dropout
        self.qkv = nn.Linear(dim, 3 * dim)
        self.out = nn.Linear(dim, dim)
        self.relative_bias = nn.Parameter(torch.zeros(heads, 2 * band + 1))

    def attention_bias(self, length: int, device) -> torch.Tensor:
        """(H, T, T) additive bias: the learned relative bias inside the band, -inf outside it."""
        pos = torch.arange(length, device=device)
        offset = pos[None, :] - pos[:, None]  # key - query
        inside = offset.abs() <= self.band
        bias = self.relative_bias[:, offset.clamp(-self.band, self.band) + self.band]  # (H, T, T)
        return bias.masked_fill(~inside, float("-inf"))

    def forward(self, x: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        batch, length, dim = x.shape
        q, k, v = self.qkv(x).view(batch, length, 3, self.heads, dim // self.heads).permute(2, 0, 3, 1, 4)
        y = F.scaled_dot_product_attention(q, k, v, attn_mask=bias, dropout_p=self.dropout if self.training else 0.0)
        return self.out(y.transpose(1, 2).reshape(batch, length, dim))


class EncoderLayer(nn.Module):
    """Pre-LayerNorm transformer layer (stable without learning-rate tricks)."""

    def __init__(self, dim: int, heads: int, ffn: int, band: int, dropout: float):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        self.attn = LocalSelfAttention(dim, heads, band, dropout)
        self.norm2 = nn.LayerNorm(dim)
        self.ffn = nn.Sequential(nn.Linear(dim, ffn), nn.GELU(), nn.Linear(ffn, dim))
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
        x = x + self.drop(self.attn(self.norm1(x), bias))
        return x + self.drop(self.ffn(self.norm2(x)))


class MusicEncoder(nn.Module):
    """Music input (B, T, C_in) -> music representation z_m (B, T, d_model), for any T."""

    def __init__(self, in_dim: int, dim: int, layers: int, heads: int, ffn: int, band: int, dropout: float = 0.1):
        super().__init__()
        self.band, self.num_layers = band, layers
        self.input = nn.Linear(in_dim, dim)
        self.layers = nn.ModuleList(EncoderLayer(dim, heads, ffn, band, dropout) for _ in range(layers))
        self.norm = nn.LayerNorm(dim)

    @property
    def receptive_field(self) -> int:
        """Frames of context each side that can influence one output frame."""
        return self.band * self.num_layers

    def _encode(self, music: torch.Tensor) -> torch.Tensor:
        x = self.input(music)
        length = x.shape[1]
        for layer in self.layers:
            x = layer(x, layer.attn.attention_bias(length, x.device))
        return self.norm(x)

    def forward(self, music: torch.Tensor, chunk: int = 1024) -> torch.Tensor:
        """Whole input at once when it is short; otherwise chunks of ``chunk`` frames with full context."""
        length = music.shape[1]
        context = self.receptive_field
        if length <= chunk + 2 * context:
            return self._encode(music)
        outputs = []
        for start in range(0, length, chunk):
            stop = min(start + chunk, length)
            lo, hi = max(0, start - context), min(length, stop + context)
            encoded = self._encode(music[:, lo:hi])
            outputs.append(encoded[:, start - lo : start - lo + (stop - start)])
        return torch.cat(outputs, dim=1)
