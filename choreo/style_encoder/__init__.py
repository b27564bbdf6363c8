"""The style encoder every family shares: the style learner + codebook network (``network``) and the
artifact around it with its own fingerprint, training and loading (``encoder``)."""

from .encoder import ENCODER_FORMAT_VERSION, EncoderConfig, StyleEncoder, load_encoder, train_style_encoder
from .network import StyleLearner, contrastive_loss, contrastive_loss_between

__all__ = [
    "ENCODER_FORMAT_VERSION", "EncoderConfig", "StyleEncoder", "StyleLearner", "contrastive_loss", "contrastive_loss_between",
    "load_encoder", "train_style_encoder",
]
