# DDP via process spawning: the strategy for Hydra sweeps (`tae train -m ...`).
defaults:
  - gpu
  - _self_
devices: -1
strategy: ddp_spawn
sync_batchnorm: true
