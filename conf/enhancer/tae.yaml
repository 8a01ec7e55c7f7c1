# TAE as a zoo enhancer: the checkpoint written by `tae train` (options must match its model config).
defaults:
  - /model/tae@_here_
  - _self_
weights: ${paths.models}/tae/best.ckpt
