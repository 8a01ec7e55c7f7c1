# Root config: `tae <stage>` and `dvc exp run` compose this with the groups below.
defaults:
  - _self_
  - enhancer: none
  - tracker: csrt
  - track: default
  - enhance: default

seed: 0

paths:
  data: data
  prepared: data/prepared
  models: models
  results: results
  metrics: metrics
  reports: reports
