# @package _global_
# Sweeps run as parallel local processes (`tae train -m launcher=joblib model.lambda_loc=0,0.5,1`).
# Use trainer=cpu or trainer=ddp_spawn inside sweeps, never trainer=ddp.
defaults:
  - override /hydra/launcher: joblib
hydra:
  launcher:
    n_jobs: 2
    backend: loky
    prefer: processes
