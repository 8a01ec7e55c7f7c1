# `tae cluster cluster=cpu`: SLURM nodes without GPUs (the embedded study, OpenCV trackers).
defaults:
  - default
  - _self_

resources:
  train:
    gpus: 0
  enhance:
    gpus: 0
  track:
    gpus: 0
