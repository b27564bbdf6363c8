"""The prototype-equipped style embedding learner (paper section 4.1, Eq. 1) and the contrastive loss (Eq. 2).

A reference dance window -> motion shifts D[t+1] - D[t] -> 2-D conv stack -> GRU -> z_motion; z_motion
queries a learnable codebook W of prototypes with H-head attention; the style embedding is the mean over
heads of the attention-weighted projected prototypes, so it is a convex combination of them.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F


class MotionEncoder(nn.Module):
    """(B, T, 42) poses -> z_motion (B, gru_units): motion shifts as a 1-channel image, convs, GRU last state."""

    def __init__(self, pose_dim: int, conv_channels: tuple[int, ...], gru_units: int):
        super().__init__()
        layers: list[nn.Module] = []
        in_ch = 1
        width = pose_dim
        for ch in conv_channels:
            layers += [
                nn.Conv2d(in_ch, ch, kernel_size=3, stride=2, padding=1),
                # GroupNorm, not BatchNorm: the same output in train and eval, for any batch size (style
                # files embed one window at a time), and no running statistics to drift under DDP.
                nn.GroupNorm(1, ch),
                nn.LeakyReLU(0.2),
            ]
            in_ch = ch
            width = (width + 1) // 2  # 3x3, stride 2, padding 1
        self.convs = nn.Sequential(*layers)
        self.gru = nn.GRU(in_ch * width, gru_units, num_layers=1, batch_first=True)

    def forward(self, poses: torch.Tensor) -> torch.Tensor:
        shifts = poses[:, 1:] - poses[:, :-1]  # (B, T-1, 42)
        x = self.convs(shifts.unsqueeze(1))  # (B, C, T', J')
        batch, channels, steps, width = x.shape
        x = x.permute(0, 2, 1, 3).reshape(batch, steps, channels * width)  # (B, T', C*J')
        _, last = self.gru(x)  # (1, B, U)
        return last[-1]


class PrototypeCodebook(nn.Module):
    """The codebook W (P, D) and the H-head attention of Eq. 1.

    attn_h = softmax(FC_z^h(z) . FC_w^h(W)^T / sqrt(D))     (B, P), sums to 1 over prototypes
    e      = mean_h  attn_h @ V_h(W)                          (B, D)
    The paper writes FC_w^h(W) for both keys and values; we give each head its own value map V_h (a
    linear map of W), which keeps e a convex combination of the projected prototypes V_h(W)_p.
    """

    def __init__(self, dim: int, num_prototypes: int, num_heads: int):
        super().__init__()
        self.dim, self.num_prototypes, self.num_heads = dim, num_prototypes, num_heads
        self.prototypes = nn.Parameter(torch.randn(num_prototypes, dim) * 0.5)  # W
        self.query = nn.Linear(dim, num_heads * dim)  # FC_z^h for all heads
        self.key = nn.Linear(dim, num_heads * dim)  # FC_w^h for all heads
        self.value = nn.Linear(dim, num_heads * dim)  # V_h for all heads

    def projected_prototypes(self) -> torch.Tensor:
        """V_h(W): (H, P, D)."""
        return self.value(self.prototypes).view(self.num_prototypes, self.num_heads, self.dim).transpose(0, 1)

    def attention(self, z_motion: torch.Tensor) -> torch.Tensor:
        """(B, D) -> attention weights (B, H, P), each head's row summing to 1."""
        batch = z_motion.shape[0]
        queries = self.query(z_motion).view(batch, self.num_heads, self.dim)  # (B, H, D)
        keys = self.key(self.prototypes).view(self.num_prototypes, self.num_heads, self.dim).transpose(0, 1)  # (H, P, D)
        logits = torch.einsum("bhd,hpd->bhp", queries, keys) / math.sqrt(self.dim)
        return torch.softmax(logits, dim=-1)

    def embed_from_attention(self, attention: torch.Tensor) -> torch.Tensor:
        """Attention weights (B, H, P) -> style embedding (B, D): Eq. 1's mean over heads."""
        values = self.projected_prototypes()  # (H, P, D)
        return torch.einsum("bhp,hpd->bd", attention, values) / self.num_heads


class StyleLearner(nn.Module):
    """Reference window (B, T, 42) -> (attention (B, H, P), style embedding (B, D))."""

    def __init__(self, pose_dim: int, conv_channels: tuple[int, ...], gru_units: int, num_prototypes: int, num_heads: int):
        super().__init__()
        self.encoder = MotionEncoder(pose_dim, conv_channels, gru_units)
        self.codebook = PrototypeCodebook(gru_units, num_prototypes, num_heads)

    def attention(self, poses: torch.Tensor) -> torch.Tensor:
        return self.codebook.attention(self.encoder(poses))

    def embed_from_attention(self, attention: torch.Tensor) -> torch.Tensor:
        return self.codebook.embed_from_attention(attention)

    def forward(self, poses: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        attention = self.attention(poses)
        return attention, self.embed_from_attention(attention)


def contrastive_loss(embeddings: torch.Tensor, labels: torch.Tensor, margin: float = 2.0) -> torch.Tensor:
    """Eq. 2 averaged over all pairs i < j of the batch.

    L(e_i, e_j) = 1/2 [(1 - Y) Dis^2 + Y max(0, m - Dis)^2], Y = 0 for the same style, 1 otherwise,
    Dis = ||e_i - e_j||. embeddings (B, D), labels (B,) integer style ids. Returns a scalar (0 for B < 2).
    """
    batch = embeddings.shape[0]
    if batch < 2:
        return embeddings.sum() * 0.0
    i, j = torch.triu_indices(batch, batch, offset=1, device=embeddings.device)
    diff = embeddings[i] - embeddings[j]
    squared = (diff * diff).sum(-1)
    distance = torch.sqrt(squared + 1e-12)  # eps: a finite gradient at Dis = 0
    different = (labels[i] != labels[j]).to(embeddings.dtype)  # Y
    loss = 0.5 * ((1 - different) * squared + different * F.relu(margin - distance) ** 2)
    return loss.mean()


def contrastive_loss_between(
    embeddings: torch.Tensor, references: torch.Tensor, labels: torch.Tensor, reference_labels: torch.Tensor, margin: float = 2.0
) -> torch.Tensor:
    """Eq. 2 averaged over all pairs (i, j) of two sets: embeddings (B, D) with labels (B,) against
    references (R, D) with reference_labels (R,). Pulls each embedding to the references of its style and
    pushes it at least ``margin`` away from the others. Returns a scalar."""
    squared = ((embeddings[:, None] - references[None]) ** 2).sum(-1)  # (B, R)
    distance = torch.sqrt(squared + 1e-12)
    different = (labels[:, None] != reference_labels[None]).to(embeddings.dtype)
    return (0.5 * ((1 - different) * squared + different * F.relu(margin - distance) ** 2)).mean()
