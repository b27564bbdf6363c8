"""The initial-pose VAE (paper Eq. 3): single poses 42 -> 128 -> 16 latent -> 128 -> 42.

Pre-trained on every pose of the training clips, then used to sample varied, plausible first poses.
"""

from __future__ import annotations

import torch
from torch import nn


def kl_to_standard_normal(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, exp(logvar)) || N(0, I)) in closed form, summed over latent dims: (B, Z) -> (B,)."""
    return 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar).sum(-1)


class PoseVAE(nn.Module):
    def __init__(self, pose_dim: int, hidden: int, latent: int):
        super().__init__()
        self.latent = latent
        self.encoder = nn.Sequential(nn.Linear(pose_dim, hidden), nn.LeakyReLU(0.2), nn.Linear(hidden, 2 * latent))
        self.decoder = nn.Sequential(nn.Linear(latent, hidden), nn.LeakyReLU(0.2), nn.Linear(hidden, pose_dim))

    def encode(self, poses: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, 42) -> mu (B, Z), logvar (B, Z)."""
        mu, logvar = self.encoder(poses).chunk(2, dim=-1)
        return mu, logvar.clamp(-10.0, 10.0)

    def decode(self, latent: torch.Tensor) -> torch.Tensor:
        return self.decoder(latent)

    def forward(self, poses: torch.Tensor, generator: torch.Generator | None = None):
        """(B, 42) -> (reconstruction (B, 42), mu, logvar)."""
        mu, logvar = self.encode(poses)
        noise = torch.randn(mu.shape, generator=generator, device=mu.device, dtype=mu.dtype)
        return self.decode(mu + noise * (0.5 * logvar).exp()), mu, logvar

    def loss(self, poses: torch.Tensor, kl_weight: float, generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
        """L1 reconstruction (mean per coordinate) + kl_weight * KL (mean per pose)."""
        reconstruction, mu, logvar = self(poses, generator)
        l1 = (reconstruction - poses).abs().mean()
        kl = kl_to_standard_normal(mu, logvar).mean()
        return {"vae": l1 + kl_weight * kl, "vae_l1": l1, "vae_kl": kl}

    @torch.no_grad()
    def sample(self, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """n poses (n, 42) decoded from z ~ N(0, I)."""
        device = next(self.parameters()).device
        return self.decode(torch.randn(n, self.latent, generator=generator, device=device))
