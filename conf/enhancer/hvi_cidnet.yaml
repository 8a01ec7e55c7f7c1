# HVI-CIDNet (CVPR 2025): supply an official .pth / pytorch_model.bin yourself (Hugging Face Fediory/HVI-CIDNet-*).
_target_: tae.enhancers.load_enhancer
name: hvi_cidnet
weights: null
# eval.py inference options; defaults = its unpaired/custom path.
# LOLv1 weights: gated: true (alpha_s 1.3). LOLv2-real: gated2 with alpha 0.84 (best_PSNR) / 0.8 (best_SSIM) / 0.82 (w_perc).
gated: false
alpha_s: 1.3
gated2: true
alpha: 1.0
gamma: 1.0
# training only: weight of the HVI-space loss; torchvision vgg19-dcbb9e9d.pth for the published perceptual term
hvi_weight: 1.0
# train.py --gamma (generalization.pth): [60, 120]
train_gamma_range: null
train_seed: 0
perceptual_weights: null
perceptual_seed: 0
