# @package _global_
# The smallest run that exercises every stage (CI's `dvc repro` and the pipeline tests): the tiny
# NightSynth preset and a few training steps. Scores are meaningless at this size.
defaults:
  - cpu
  - _self_

dataset:
  preset: tiny
datasets:
  synth:
    preset: tiny
train:
  epochs: 1
  batch_size: 4
  data:
    crop_size: 64
    frame_stride: 4
    samples_per_epoch: 8
    val_frame_stride: 10
train_enhancer:
  data:
    crop_size: 96   # the smallest crop SCT's AlexNet perceptual loss takes (pipelines/table2)
train_tracker:
  epochs: 1
  optim: {warmup_epochs: 0}   # budget=cpu's one warm-up epoch needs a second epoch after it
  batch_size: 2
  pairs_per_epoch: 4
  val_repeats: 1
  network: {backbone_width: 0.125, head_channels: 32, embed_channels: 32}
evaluation:
  n_bootstrap: 200
