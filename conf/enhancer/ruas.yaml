_target_: tae.enhancers.load_enhancer
name: ruas
weights: null  # ckpt/lol.pt | ckpt/upe.pt | ckpt/dark.pt, matching variant
variant: lol
ycbcr_quirk: true  # official loss quirk (training only), see tae.losses.smoothness
