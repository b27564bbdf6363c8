"""The paper's family, GenDance, in a room of its own.

=============  ===========================================================================================
module         what it holds
=============  ===========================================================================================
``model``      :class:`GenDance`: the four networks composed; ``forward`` for training, ``generate`` for a song
``config``     ``ModelConfig`` (paper / choreo / tiny) and ``TrainConfig``, stored in every checkpoint
``nets/``      the music encoder, the autoregressive LSTM (+ its numpy roll-out), the initial-pose VAE
``losses``     the motion-energy, pose-spread and beat-accent losses
``train``      the training loop: VAE pre-training, Eq. 5, torchrun, checkpoints, exact resume
=============  ===========================================================================================

Its style learner is the shared one (``choreo.style_encoder.network``), trained jointly here.
"""

from .model import INERT_NEW_FIELDS, GenDance  # noqa: F401 - importing registers the family

__all__ = ["GenDance", "INERT_NEW_FIELDS"]
