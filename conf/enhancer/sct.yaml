# SCT ("Tracker Meets Night", RA-L 2022): supply the official model_latest.pth yourself (Baidu, code sctn).
_target_: tae.enhancers.load_enhancer
name: sct
weights: null
# training only: pysot alexnet-bn.pth for the published loss; null = frozen seeded random AlexNet (substitute)
perceptual_weights: null
perceptual_seed: 0
