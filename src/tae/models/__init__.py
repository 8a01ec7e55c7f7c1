"""TAE building blocks (plain ``nn.Module``s and losses; no Lightning here).

``features`` (the U-Net/FPN feature extractor), ``objectness`` (head, Gaussian soft label,
L_loc), ``mask`` (the 3-layer enhancement-mask CNN), ``curves`` (Gamma/Log/Sigmoid and the
learnable alpha), ``gpp`` (the Global Parameter Predictor of the fusion weights). The registered
enhancer that assembles them is ``tae.enhancers.tae.TAE``.
"""

from tae.models.curves import AlphaParameter, fuse_curves, gamma_curve, log_curve, sigmoid_curve
from tae.models.features import FeatureExtractor
from tae.models.gpp import GlobalParameterPredictor
from tae.models.mask import MaskCNN
from tae.models.objectness import ObjectnessHead, box_mask, dice_loss, localisation_loss, soft_label

__all__ = [
    "AlphaParameter",
    "FeatureExtractor",
    "GlobalParameterPredictor",
    "MaskCNN",
    "ObjectnessHead",
    "box_mask",
    "dice_loss",
    "fuse_curves",
    "gamma_curve",
    "localisation_loss",
    "log_curve",
    "sigmoid_curve",
    "soft_label",
]
