# @package _global_
# Table 3: the ablation Baseline / +TA / +TA+MC, each trained from config alone and run in front of one tracker.
defaults:
  - /enhancer@models.tae_baseline: tae
  - /enhancer@models.tae_ta: tae
  - _self_

models:
  tae_baseline: {target_aware: false, multi_curve: false}
  tae_ta: {target_aware: true, multi_curve: false}
enhancers:
  tae_baseline: {_target_: tae.enhancers.load_enhancer, name: tae, weights: "${paths.models}/tae_baseline/last.ckpt", options_from_checkpoint: true}
  tae_ta: {_target_: tae.enhancers.load_enhancer, name: tae, weights: "${paths.models}/tae_ta/last.ckpt", options_from_checkpoint: true}

pipeline:
  models: [tae_baseline, tae_ta, tae]
  trained_enhancers: []
  enhancers: [tae_baseline, tae_ta, tae]
  trackers: [lpat, csrt]

report:
  tables:
    - name: table3
      layout: enhancer_rows
      enhancers: [tae_baseline, tae_ta, tae]
      row_labels: {tae_baseline: Baseline, tae_ta: Baseline+TA, tae: Baseline+TA+MC}
      metrics: [auc, norm_precision]
      caption: Ablation of TAE (TA target-aware guidance, MC multi-curve fusion).
