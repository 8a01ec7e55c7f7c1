# TAE on the U-Net/FPN feature extractor (docs/reference/tae.md, "The U-Net model"):
# gated mask, the paper's weighted-sum fusion, full-resolution 32-channel mask CNN. `tae train model=tae_unet`.
defaults:
  - /enhancer/tae@_here_
  - _self_
backbone: unet
mask_hidden: 32
mask_stride: 1
fusion: weighted_sum
