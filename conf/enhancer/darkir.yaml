# DarkIR (CVPR 2025), DarkIR-m (width 32, DarkIR_384.pt): supply the checkpoint yourself (Hugging Face Cidaut/DarkIR).
# width: 64 builds DarkIR-l (DarkIR_64width.pt).
_target_: tae.enhancers.load_enhancer
name: darkir
weights: null
width: 32
# inference.py Resize option: halve frames with a side >= 1500 px (off in the official configs)
resize_large: false
# training only: torchvision vgg19-dcbb9e9d.pth for the published perceptual term; optional terms off as in the released config
perceptual_weights: null
perceptual_seed: 0
frequency_weight: 0.0
side_loss_weight: 0.0
