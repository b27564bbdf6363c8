"""Dance generator families behind one interface (``base.Generator``), registered explicitly.

=============  ========================================================================================
family         what it is
=============  ========================================================================================
``gendance``   the paper's autoregressive LSTM (``gendance.GenDance``, its own package): gendance-v1 / -v2
``baseline``   a random real window of the style (``baseline.BaselineGenerator``): the yardstick
``graph``      real coach moves chosen by the style embedding, re-timed to the beats (``graph.GraphGenerator``)
``tokens``     VQ-VAE motion tokens + a transformer prior with style guidance (``tokens.TokensGenerator``)
=============  ========================================================================================

Importing this package imports every family module below, so ``FAMILIES`` is complete and the same
in every process (timm's explicit registry, not a plug-in scan).
"""

from . import baseline, gendance, graph, tokens  # noqa: F401 - each module registers its family
from .base import FAMILIES, Generator, generator_from_payload, load_generator, register_family, save_generator

__all__ = ["FAMILIES", "Generator", "generator_from_payload", "load_generator", "register_family", "save_generator"]
