# Root config: `tae <stage>` and `dvc exp run` compose this with the groups below.
defaults:
  - dataset: synth
  - _self_
  - launcher: basic
  - optional local: default

seed: 0

paths:
  data: data
  prepared: data/prepared
  models: models
  results: results
  metrics: metrics
  reports: reports
