# DarkLighter (IROS 2021). weights: the official snapshots/Epoch193.pth (user-supplied).
_target_: tae.enhancers.load_enhancer
name: darklighter
weights: null
perceptual: structure   # structure (substitute, default) | vgg16 (official; needs vgg16_weights) | none
vgg16_weights: null     # torchvision vgg16 ImageNet state dict, only for perceptual=vgg16
structure_weight: 1.0
seed: 0
