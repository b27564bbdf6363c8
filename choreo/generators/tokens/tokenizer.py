"""The motion tokenizer: a 1D-conv VQ-VAE over pose sequences (T, 42) -> token ids (T / 2**levels, groups).

    poses (B, T, 42) model space -> standardise -> Conv1d encoder (stride-2 levels) -> (B, code_dim, T/4)
        -> split in ``groups`` parts, each -> nearest code of its own EMA codebook (K codes) -> ids (B, T/4, G)
    token ids -> codes -> Conv1d decoder (nearest upsampling levels) -> (B, T, 42) model space

The codebook is learned by exponential moving averages of the encoder outputs assigned to each code
(no codebook gradient), codes nobody used for a while are restarted on random encoder outputs of the
batch, and a commitment loss keeps the encoder near its codes. The decoder is convolutional, so a whole
song of tokens is decoded in one pass: no window boundaries, no seams.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from ...constants import POSE_DIM


class ResBlock(nn.Module):
    def __init__(self, channels: int, dilation: int):
        super().__init__()
        self.conv1 = nn.Conv1d(channels, channels, 3, padding=dilation, dilation=dilation)
        self.conv2 = nn.Conv1d(channels, channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.conv2(F.gelu(self.conv1(F.gelu(x))))


class EMAQuantizer(nn.Module):
    """Nearest-code quantiser with an EMA-updated codebook and dead-code restart."""

    def __init__(self, num_codes: int, dim: int, decay: float, dead_threshold: float):
        super().__init__()
        self.num_codes, self.dim, self.decay, self.dead_threshold = num_codes, dim, decay, dead_threshold
        self.register_buffer("codebook", torch.randn(num_codes, dim) * 0.1)
        self.register_buffer("cluster_size", torch.ones(num_codes))
        self.register_buffer("embed_sum", self.codebook.clone())
        self.register_buffer("initialised", torch.zeros(()))

    def nearest(self, flat: torch.Tensor) -> torch.Tensor:
        """(N, D) -> (N,) index of the nearest code (squared Euclidean)."""
        cb = self.codebook
        dist = (flat * flat).sum(1, keepdim=True) - 2 * flat @ cb.t() + (cb * cb).sum(1)[None]
        return dist.argmin(1)

    @torch.no_grad()
    def _update(self, flat: torch.Tensor, idx: torch.Tensor, generator: torch.Generator | None) -> int:
        if self.initialised.item() == 0:  # first batch: codes = random encoder outputs
            pick = torch.randint(len(flat), (self.num_codes,), generator=generator)
            self.codebook.copy_(flat[pick])
            self.embed_sum.copy_(flat[pick])
            self.cluster_size.fill_(1.0)
            self.initialised.fill_(1.0)
            return 0
        onehot = F.one_hot(idx, self.num_codes).to(flat.dtype)
        self.cluster_size.mul_(self.decay).add_(onehot.sum(0), alpha=1 - self.decay)
        self.embed_sum.mul_(self.decay).add_(onehot.t() @ flat, alpha=1 - self.decay)
        n = self.cluster_size.sum()
        size = (self.cluster_size + 1e-5) / (n + self.num_codes * 1e-5) * n
        self.codebook.copy_(self.embed_sum / size[:, None])
        dead = self.cluster_size < self.dead_threshold
        n_dead = int(dead.sum())
        if n_dead:
            pick = torch.randint(len(flat), (n_dead,), generator=generator)
            self.codebook[dead] = flat[pick]
            self.embed_sum[dead] = flat[pick]
            self.cluster_size[dead] = 1.0
        return n_dead

    def forward(self, z: torch.Tensor, generator: torch.Generator | None = None):
        """z (B, D, N) -> (quantised z with straight-through gradient, ids (B, N), commitment loss, info)."""
        b, d, n = z.shape
        flat = z.permute(0, 2, 1).reshape(-1, d)
        idx = self.nearest(flat)
        restarted = 0
        if self.training:
            restarted = self._update(flat.detach(), idx, generator)
            idx = self.nearest(flat)  # after the update (and the first-batch init)
        q = self.codebook[idx]
        commit = F.mse_loss(flat, q.detach())
        q = flat + (q - flat).detach()
        counts = torch.bincount(idx, minlength=self.num_codes).float()
        probs = counts / counts.sum()
        perplexity = torch.exp(-(probs * torch.log(probs + 1e-10)).sum())
        info = {"perplexity": float(perplexity), "restarted": restarted}
        return q.view(b, n, d).permute(0, 2, 1), idx.view(b, n), commit, info


class MotionTokenizer(nn.Module):
    """Conv VQ-VAE: ``encode`` (B, T, 42) -> ids (B, T / factor), ``decode`` ids -> (B, T, 42)."""

    def __init__(self, channels: int, code_dim: int, num_codes: int, levels: int, ema_decay: float, dead_threshold: float, groups: int = 1):
        super().__init__()
        self.levels, self.groups, self.code_dim = levels, groups, code_dim
        self.factor = 2**levels
        enc = [nn.Conv1d(POSE_DIM, channels, 3, padding=1)]
        for i in range(levels):
            enc += [ResBlock(channels, 1), nn.Conv1d(channels, channels, 4, stride=2, padding=1)]
        enc += [ResBlock(channels, 1), ResBlock(channels, 3), nn.GELU(), nn.Conv1d(channels, groups * code_dim, 1)]
        self.encoder = nn.Sequential(*enc)
        dec = [nn.Conv1d(groups * code_dim, channels, 3, padding=1), ResBlock(channels, 1), ResBlock(channels, 3)]
        for i in range(levels):
            dec += [nn.Upsample(scale_factor=2, mode="nearest"), nn.Conv1d(channels, channels, 3, padding=1), ResBlock(channels, 1)]
        dec += [nn.GELU(), nn.Conv1d(channels, POSE_DIM, 3, padding=1)]
        self.decoder = nn.Sequential(*dec)
        self.quantizers = nn.ModuleList(EMAQuantizer(num_codes, code_dim, ema_decay, dead_threshold) for _ in range(groups))
        self.register_buffer("pose_mean", torch.zeros(POSE_DIM))
        self.register_buffer("pose_std", torch.ones(POSE_DIM))

    @property
    def num_codes(self) -> int:
        return self.quantizers[0].num_codes

    def _pad(self, poses: torch.Tensor) -> torch.Tensor:
        """Repeat the last frame up to a multiple of the downsampling factor."""
        extra = (-poses.shape[1]) % self.factor
        if extra:
            poses = torch.cat([poses, poses[:, -1:].expand(-1, extra, -1)], 1)
        return poses

    def latents(self, poses: torch.Tensor) -> torch.Tensor:
        x = (self._pad(poses) - self.pose_mean) / self.pose_std
        return self.encoder(x.transpose(1, 2))

    def forward(self, poses: torch.Tensor, generator: torch.Generator | None = None):
        """poses (B, T, 42) model space, T a multiple of the factor -> (reconstruction (B, T, 42) standardised,
        target (B, T, 42) standardised, commitment loss, info)."""
        z = self.latents(poses)
        parts = [quantizer(zg, generator) for quantizer, zg in zip(self.quantizers, z.split(self.code_dim, 1))]
        q = torch.cat([p[0] for p in parts], 1)
        commit = sum(p[2] for p in parts) / self.groups
        info = {"perplexity": sum(p[3]["perplexity"] for p in parts) / self.groups, "restarted": sum(p[3]["restarted"] for p in parts)}
        recon = self.decoder(q).transpose(1, 2)
        target = (poses - self.pose_mean) / self.pose_std
        return recon[:, : poses.shape[1]], target, commit, info

    @torch.no_grad()
    def encode(self, poses: torch.Tensor) -> torch.Tensor:
        """(B, T, 42) model space -> token ids (B, ceil(T / factor), groups) int64."""
        z = self.latents(poses)
        b, _, n = z.shape
        ids = [q.nearest(zg.permute(0, 2, 1).reshape(-1, self.code_dim)).view(b, n) for q, zg in zip(self.quantizers, z.split(self.code_dim, 1))]
        return torch.stack(ids, -1)

    @torch.no_grad()
    def decode(self, ids: torch.Tensor) -> torch.Tensor:
        """Token ids (B, N, groups) -> poses (B, N * factor, 42) model space."""
        q = torch.cat([quantizer.codebook[ids[..., g]] for g, quantizer in enumerate(self.quantizers)], -1).permute(0, 2, 1)
        return self.decoder(q).transpose(1, 2) * self.pose_std + self.pose_mean
