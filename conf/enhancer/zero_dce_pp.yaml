_target_: tae.enhancers.load_enhancer
name: zero_dce_pp
weights: null  # Zero-DCE++/snapshots_Zero_DCE++/Epoch99.pth
scale_factor: 12
train_scale_factor: 1
