# @package _global_
# Sweeps (`tae <stage> -m ...`) run one job after another in this process.
defaults:
  - override /hydra/launcher: basic
