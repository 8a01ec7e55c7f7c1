# Root config: `tae <stage>` and `dvc exp run` compose this with the groups below.
defaults:
  - _self_
  - dataset: synth
  - model: tae
  - trainer: cpu
  - train: default
  - train_enhancer: default
  - train_tracker: default
  - export: default
  - enhancer: none
  - tracker: csrt
  - track: default
  - enhance: default
  - evaluation: default
  - report: default
  - pipeline: default
  - budget: cpu
  - launcher: basic
  - cluster: default
  - experiment: null
  - optional local: default

seed: 0
resume: false
mlflow:
  enabled: true   # prepare, evaluate and report log to MLflow (train/enhance/track have their own switch)   # `tae train resume=true`: continue from ${train.out_dir}/last.ckpt

paths:
  data: data
  prepared: data/prepared
  models: models
  results: results
  metrics: metrics
  reports: reports
  plots: plots
  code: .          # the repository root as seen from the dvc.yaml being run (pipelines/<name>: ../..)
