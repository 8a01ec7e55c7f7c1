# HighlightNet (IROS 2022). weights: the official snapshots/Epoch99.pth (user-supplied).
_target_: tae.enhancers.load_enhancer
name: highlightnet
weights: null
fix_global_grad: false  # false = official .item(): the transformer branch gets no gradient
seed: 0
