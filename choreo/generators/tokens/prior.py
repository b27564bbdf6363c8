"""The token prior: a small causal GPT over motion-token ids, conditioned on music and style.

Input at token step t (predicting token y_t, which covers frames [f*t, f*(t+1)) of the dance):

    x_t = sum_g token_embedding_g(y_{t-1, g}) + music_t + style

A token step holds one id per codebook group (product quantisation, ``groups`` codebooks): group 0 is
predicted from the transformer state h_t, group g from h_t + sum_{j<g} cond_embedding_g(y_{t, j}), so
the groups of one step are sampled one after the other, each knowing the ones before.

* ``music_t``: the f frames of music input of step t (41 channels each, audio z-scored with the train
  statistics), concatenated, projected to d and smoothed by a non-causal conv over token steps (it sees
  ``music_lookahead`` steps ahead: the music is known in advance).
* ``style``: the style embedding (D = 128, frozen style encoder) projected to d, or a learned null vector
  (classifier-free guidance: dropped in training with probability ``style_drop``).

Attention is causal over a sliding band of ``context`` tokens with rotary position encoding (relative),
in training (sequences longer than the band) as in generation, where a rolling key/value cache of
``context`` entries per layer makes each new token O(context): any song length, no seams.
"""

from __future__ import annotations


import torch
import torch.nn.functional as F
from torch import nn

from ...constants import HAS_AUDIO, MUSIC_INPUT_DIM, NUM_AUDIO_FEATURES


def rope_tables(positions: torch.Tensor, head_dim: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Rotary tables (N, head_dim/2) for integer positions (N,)."""
    inv = 1.0 / (10000 ** (torch.arange(0, head_dim, 2, dtype=torch.float32) / head_dim))
    angles = positions.float()[:, None] * inv[None]
    return torch.cos(angles), torch.sin(angles)


def rope_matrices(positions: torch.Tensor, head_dim: int) -> torch.Tensor:
    """Per position the (3, dh, dh) right-multiplied maps of one (q, k, v) triple: q and k rotated exactly as
    :func:`apply_rope` does (``x @ M == apply_rope(x)``), v unchanged. (N, 3, dh, dh)."""
    cos, sin = rope_tables(positions, head_dim)
    n, half = cos.shape
    rot = torch.zeros(n, head_dim, head_dim)
    i = torch.arange(half)
    rot[:, i, i] = cos
    rot[:, i + half, i + half] = cos
    rot[:, i + half, i] = -sin  # out[a] = x[a] cos - x[b] sin
    rot[:, i, i + half] = sin  # out[b] = x[a] sin + x[b] cos
    eye = torch.eye(head_dim).expand(n, head_dim, head_dim)
    return torch.stack([rot, rot, eye], 1)


def apply_rope(x: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor) -> torch.Tensor:
    """x (..., N, head_dim) rotated pairwise (first half / second half) by the tables (N, head_dim/2)."""
    half = x.shape[-1] // 2
    a, b = x[..., :half], x[..., half:]
    return torch.cat([a * cos - b * sin, a * sin + b * cos], -1)


class Block(nn.Module):
    def __init__(self, d: int, heads: int, ffn_mult: int, dropout: float):
        super().__init__()
        self.heads, self.head_dim = heads, d // heads
        self.ln1, self.ln2 = nn.LayerNorm(d), nn.LayerNorm(d)
        self.qkv = nn.Linear(d, 3 * d)
        self.proj = nn.Linear(d, d)
        self.fc1, self.fc2 = nn.Linear(d, ffn_mult * d), nn.Linear(ffn_mult * d, d)
        self.dropout = dropout

    def _qkv(self, x: torch.Tensor, cos, sin):
        b, n, d = x.shape
        q, k, v = self.qkv(self.ln1(x)).view(b, n, 3, self.heads, self.head_dim).permute(2, 0, 3, 1, 4)
        return apply_rope(q, cos, sin), apply_rope(k, cos, sin), v

    def _finish(self, x: torch.Tensor, att: torch.Tensor) -> torch.Tensor:
        b, h, n, dh = att.shape
        p = self.dropout if self.training else 0.0
        x = x + F.dropout(self.proj(att.transpose(1, 2).reshape(b, n, h * dh)), p, self.training)
        return x + F.dropout(self.fc2(F.gelu(self.fc1(self.ln2(x)))), p, self.training)

    def forward(self, x: torch.Tensor, cos, sin, mask: torch.Tensor) -> torch.Tensor:
        q, k, v = self._qkv(x, cos, sin)
        att = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, dropout_p=self.dropout if self.training else 0.0)
        return self._finish(x, att)

    def tensors(self) -> tuple:
        """The weights :meth:`step` reads, fetched once (attribute look-ups on modules are not free)."""
        return (self.ln1.weight, self.ln1.bias, self.qkv.weight, self.qkv.bias, self.proj.weight, self.proj.bias,
                self.ln2.weight, self.ln2.bias, self.fc1.weight, self.fc1.bias, self.fc2.weight, self.fc2.bias)  # fmt: skip

    def step(self, x: torch.Tensor, rotation: torch.Tensor, cache: torch.Tensor, slot: int, filled: int, tensors: tuple | None = None) -> torch.Tensor:
        """One token x (B, 1, d) at a position whose rotary map is ``rotation`` (3, dh, dh) (q, k rotated,
        v identity: :func:`rope_matrices`); ``cache`` (B, 2, H, L, dh) is written at ``slot`` and the
        first ``filled`` slots are attended to. The same maths as :meth:`forward`, fewer tensor ops."""
        ln1w, ln1b, qkvw, qkvb, projw, projb, ln2w, ln2b, fc1w, fc1b, fc2w, fc2b = tensors or self.tensors()
        b, _, d = x.shape  # functional calls: a module call costs more than these tiny products
        qkv = F.linear(F.layer_norm(x, (d,), ln1w, ln1b), qkvw, qkvb)
        qkv = qkv.view(b, 3, self.heads, 1, self.head_dim) @ rotation[None, :, None]  # (B, 3, H, 1, dh)
        cache[:, :, :, slot : slot + 1] = qkv[:, 1:]
        att = F.scaled_dot_product_attention(qkv[:, 0], cache[:, 0, :, :filled], cache[:, 1, :, :filled])  # (B, H, 1, dh)
        x = x + F.linear(att.view(b, 1, d), projw, projb)
        return x + F.linear(F.gelu(F.linear(F.layer_norm(x, (d,), ln2w, ln2b), fc1w, fc1b)), fc2w, fc2b)


class TokenPrior(nn.Module):
    def __init__(
        self, num_codes: int, factor: int, style_dim: int, d: int, layers: int, heads: int, ffn_mult: int,
        context: int, dropout: float, music_lookahead: int, groups: int = 1,
    ):
        super().__init__()
        self.num_codes, self.factor, self.context, self.d, self.groups = num_codes, factor, context, d, groups
        self.token_embedding = nn.Embedding(groups * num_codes, d)  # group g's id k is row g * K + k
        self.cond_embedding = nn.Embedding(groups * num_codes, d)  # the same step's earlier groups, for the later heads
        self.music_in = nn.Linear(factor * MUSIC_INPUT_DIM, d)
        self.music_conv = nn.Conv1d(d, d, 2 * music_lookahead + 1, padding=music_lookahead)
        self.style_in = nn.Linear(style_dim, d)
        self.null_style = nn.Parameter(torch.zeros(d))
        self.blocks = nn.ModuleList(Block(d, heads, ffn_mult, dropout) for _ in range(layers))
        self.ln_f = nn.LayerNorm(d)
        self.heads = nn.ModuleList(nn.Linear(d, num_codes) for _ in range(groups))
        self.register_buffer("group_offset", torch.arange(groups) * num_codes)
        self.register_buffer("music_mean", torch.zeros(NUM_AUDIO_FEATURES))
        self.register_buffer("music_std", torch.ones(NUM_AUDIO_FEATURES))
        self.apply(self._init)

    @staticmethod
    def _init(module):
        if isinstance(module, (nn.Linear, nn.Embedding)):
            nn.init.normal_(module.weight, std=0.02)
            if isinstance(module, nn.Linear) and module.bias is not None:
                nn.init.zeros_(module.bias)

    # ------------------------------------------------------------------------------------ conditioning
    def normalize_music(self, raw: torch.Tensor) -> torch.Tensor:
        """Raw music input (..., T, 41) -> audio z-scored (0 where has_audio = 0), rhythm channels as they are."""
        audio = (raw[..., :NUM_AUDIO_FEATURES] - self.music_mean) / self.music_std
        audio = audio * raw[..., HAS_AUDIO : HAS_AUDIO + 1]
        return torch.cat([audio, raw[..., NUM_AUDIO_FEATURES:]], -1)

    def music_steps(self, music: torch.Tensor) -> torch.Tensor:
        """Normalised music (B, T, 41), T a multiple of the factor -> per-token-step features (B, T/f, d)."""
        b, t, c = music.shape
        x = self.music_in(music.reshape(b, t // self.factor, self.factor * c))
        return F.gelu(self.music_conv(x.transpose(1, 2))).transpose(1, 2) + x

    def style_vector(self, style: torch.Tensor | None, batch: int, drop: torch.Tensor | None = None) -> torch.Tensor:
        """(B, D) embeddings -> (B, d); None (or rows where ``drop`` is True) -> the learned null style."""
        null = self.null_style[None].expand(batch, -1)
        if style is None:
            return null
        vec = self.style_in(style)
        return vec if drop is None else torch.where(drop[:, None], null, vec)

    # ------------------------------------------------------------------------------------ training
    def embed_tokens(self, ids: torch.Tensor) -> torch.Tensor:
        """(..., G) ids -> (..., d): the sum of the groups' embeddings."""
        return self.token_embedding(ids + self.group_offset).sum(-2)

    def group_logits(self, h: torch.Tensor, ids: torch.Tensor, g: int) -> torch.Tensor:
        """Logits (..., K) of group g from the state h (..., d) and the same step's ids (..., G) (only j < g read)."""
        if g:
            h = h + self.cond_embedding(ids[..., :g] + self.group_offset[:g]).sum(-2)
        return self.heads[g](h)

    def forward(self, prev_tokens: torch.Tensor, music: torch.Tensor, style_vec: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """prev_tokens (B, N, G) = y_{t-1}, music (B, N, d) from :meth:`music_steps`, style (B, d), targets
        (B, N, G) = y_t (teacher forcing of the earlier groups) -> logits (B, N, G, K)."""
        n = prev_tokens.shape[1]
        x = self.embed_tokens(prev_tokens) + music + style_vec[:, None]
        cos, sin = rope_tables(torch.arange(n), self.d // self.blocks[0].heads)
        i = torch.arange(n)
        allowed = (i[None] <= i[:, None]) & (i[:, None] - i[None] < self.context)  # causal band
        mask = torch.zeros(n, n).masked_fill(~allowed, float("-inf"))
        for block in self.blocks:
            x = block(x, cos, sin, mask)
        h = self.ln_f(x)
        return torch.stack([self.group_logits(h, targets, g) for g in range(self.groups)], -2)

    # ------------------------------------------------------------------------------------ generation
    def new_cache(self, batch: int) -> list[torch.Tensor]:
        block = self.blocks[0]
        return [torch.zeros(batch, 2, block.heads, self.context, block.head_dim) for _ in self.blocks]
