"""The "tokens" family: VQ-VAE motion tokens + an autoregressive transformer prior (Bailando-style).

``tokenizer.py`` (the VQ-VAE), ``prior.py`` (the GPT), ``family.py`` (:class:`TokensGenerator`,
registered as family ``"tokens"``), ``train.py`` (the two training stages).
"""

from .family import TokensConfig, TokensGenerator

__all__ = ["TokensConfig", "TokensGenerator"]
