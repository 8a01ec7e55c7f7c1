# LDEnhancer (2024). weights: the official SOT_test/enhancer/LDEnhancer/ckpt/model.pth (user-supplied).
_target_: tae.enhancers.load_enhancer
name: ldenhancer
weights: null
pad_multiple: 16        # the network needs multiples of 16; 8 reproduces the harness (errors where it would break)
seed: 0
