"""The music encoder (paper section 4.3): transformer layers over the per-frame music input.

Two choices the paper leaves open, made so that a song of any length encodes the same way as a 4-second
training window:
- Local (banded) attention: each frame attends to +-``band`` frames per layer, so the receptive field is
  ``layers * band`` frames each side and memory is bounded.
- Positions as a learned relative bias per head and offset (-band..band) added to the attention logits,
  instead of absolute sinusoidal positions: a 5-minute song never asks for a position the model did not
  see in training, and the encoder is translation-invariant, which makes chunked encoding exact.
The banded attention is computed blockwise: the frames are cut into blocks of ``band`` frames, and each
block's queries meet only the keys of its own and its two neighbouring blocks. That is exactly the banded
attention (tests check it against the dense masked version), in time and memory linear in the length, so a
whole song is one pass with no chunk seams.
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
        """(H, T, T) additive bias of the dense version: the learned relative bias inside the band, -inf
        outside it. Only ``dense_forward`` (the reference the tests compare with) uses it."""
        pos = torch.arange(length, device=device)
        offset = pos[None, :] - pos[:, None]  # key - query
        inside = offset.abs() <= self.band
        bias = self.relative_bias[:, offset.clamp(-self.band, self.band) + self.band]  # (H, T, T)
        return bias.masked_fill(~inside, float("-inf"))

    def _qkv(self, x: torch.Tensor):
        batch, length, dim = x.shape
        return self.qkv(x).view(batch, length, 3, self.heads, dim // self.heads).permute(2, 0, 3, 1, 4)  # 3 x (B, H, T, d)

    def dense_forward(self, x: torch.Tensor) -> torch.Tensor:
        """The same attention with a dense (T, T) mask: O(T^2), the reference for ``forward``."""
        batch, length, dim = x.shape
        q, k, v = self._qkv(x)
        y = F.scaled_dot_product_attention(q, k, v, attn_mask=self.attention_bias(length, x.device), dropout_p=self.dropout if self.training else 0.0)
        return self.out(y.transpose(1, 2).reshape(batch, length, dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, T, D) -> (B, T, D), blockwise: blocks of ``band`` queries against 3 blocks of keys."""
        batch, length, dim = x.shape
        if length == 0:
            return self.out(x)
        size = self.band
        blocks = -(-length // size)
        pad = blocks * size - length
        q, k, v = self._qkv(x)
        q = F.pad(q, (0, 0, 0, pad)).view(batch, self.heads, blocks, size, dim // self.heads)  # (B, H, nb, bs, d)
        # keys of block i: frames (i - 1) * bs ... (i + 2) * bs - 1 of the sequence padded by bs in front
        k, v = (F.pad(t, (0, 0, size, pad + size)).unfold(2, 3 * size, size).transpose(-1, -2) for t in (k, v))
        query = torch.arange(blocks * size, device=x.device).view(blocks, size, 1)
        key = (torch.arange(blocks, device=x.device).view(blocks, 1, 1) - 1) * size + torch.arange(3 * size, device=x.device)
        offset = key - query  # (nb, bs, 3bs)
        valid = (offset.abs() <= self.band) & (key >= 0) & (key < length)
        bias = self.relative_bias[:, offset.clamp(-self.band, self.band) + self.band]  # (H, nb, bs, 3bs)
        bias = bias.masked_fill(~valid, float("-inf"))
        y = F.scaled_dot_product_attention(q, k, v, attn_mask=bias, dropout_p=self.dropout if self.training else 0.0)
        y = y.reshape(batch, self.heads, blocks * size, dim // self.heads)[:, :, :length]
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

    def forward(self, x: torch.Tensor, dense: bool = False) -> torch.Tensor:
        attention = self.attn.dense_forward if dense else self.attn
        x = x + self.drop(attention(self.norm1(x)))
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

    def forward(self, music: torch.Tensor, dense: bool = False) -> torch.Tensor:
        """The whole input in one pass (``dense=True``: the O(T^2) reference of the same maths)."""
        x = self.input(music)
        for layer in self.layers:
            x = layer(x, dense)
        return self.norm(x)
