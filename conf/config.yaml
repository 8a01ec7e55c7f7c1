# Root config: `tae <stage>` and `dvc exp run` compose this with the groups below.
defaults:
  - dataset: synth
  - _self_
  - model: tae
  - trainer: cpu
  - train: default
  - export: default
  - launcher: basic
  - experiment: null
  - optional local: default

seed: 0
resume: false   # `tae train resume=true`: continue from ${train.out_dir}/last.ckpt

paths:
  data: data
  prepared: data/prepared
  models: models
  results: results
  metrics: metrics
  reports: reports
