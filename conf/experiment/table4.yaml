# @package _global_
# Table 4: sensitivity to λloc (0, 0.5, 1.0, 1.5, 2.0), one TAE trained per value.
defaults:
  - /enhancer@models.tae_lloc0_0: tae
  - /enhancer@models.tae_lloc0_5: tae
  - /enhancer@models.tae_lloc1_0: tae
  - /enhancer@models.tae_lloc1_5: tae
  - /enhancer@models.tae_lloc2_0: tae
  - _self_

models:
  tae_lloc0_0: {lambda_loc: 0.0}
  tae_lloc0_5: {lambda_loc: 0.5}
  tae_lloc1_0: {lambda_loc: 1.0}
  tae_lloc1_5: {lambda_loc: 1.5}
  tae_lloc2_0: {lambda_loc: 2.0}
enhancers:
  tae_lloc0_0: {_target_: tae.enhancers.load_enhancer, name: tae, weights: "${paths.models}/tae_lloc0_0/last.ckpt", options_from_checkpoint: true}
  tae_lloc0_5: {_target_: tae.enhancers.load_enhancer, name: tae, weights: "${paths.models}/tae_lloc0_5/last.ckpt", options_from_checkpoint: true}
  tae_lloc1_0: {_target_: tae.enhancers.load_enhancer, name: tae, weights: "${paths.models}/tae_lloc1_0/last.ckpt", options_from_checkpoint: true}
  tae_lloc1_5: {_target_: tae.enhancers.load_enhancer, name: tae, weights: "${paths.models}/tae_lloc1_5/last.ckpt", options_from_checkpoint: true}
  tae_lloc2_0: {_target_: tae.enhancers.load_enhancer, name: tae, weights: "${paths.models}/tae_lloc2_0/last.ckpt", options_from_checkpoint: true}

pipeline:
  models: [tae_lloc0_0, tae_lloc0_5, tae_lloc1_0, tae_lloc1_5, tae_lloc2_0]
  trained_enhancers: []
  enhancers: [tae_lloc0_0, tae_lloc0_5, tae_lloc1_0, tae_lloc1_5, tae_lloc2_0]
  trackers: [lpat, csrt]

report:
  tables:
    - name: table4
      layout: enhancer_rows
      enhancers: [tae_lloc0_0, tae_lloc0_5, tae_lloc1_0, tae_lloc1_5, tae_lloc2_0]
      include_baseline: false
      deltas: false
      row_header: λloc
      row_labels: {tae_lloc0_0: '0.0', tae_lloc0_5: '0.5', tae_lloc1_0: '1.0', tae_lloc1_5: '1.5', tae_lloc2_0: '2.0'}
      caption: Sensitivity of TAE to the localisation loss weight λloc.
  figures:
    enhancer: tae_lloc1_0
