_target_: tae.enhancers.load_enhancer
name: sci
weights: null  # weights/medium.pt (or easy.pt, difficult.pt)
stages: 3
ycbcr_quirk: true  # official loss quirk (training only), see tae.losses.smoothness
