# @package _global_
# The embedded pipeline's CPU budget (a few minutes on 2 cores): small crops, few samples and epochs.
# `budget=paper` restores the paper's settings.
train:
  # 16 x 96 crops at batch 4: 384 optimiser steps; the objectness IoU on the test crops is 0.18 at
  # 96 steps, 0.26 at 384 and no higher at 768 or 1,152 (benchmarks/tae_candidates.py, docs/measurements/tae-ablation.md)
  epochs: 16
  batch_size: 4
  num_workers: 0
  data:
    crop_size: 128
    frame_stride: 2
    samples_per_epoch: 96
    val_frame_stride: 4
    cache_frames: 256
  optim:
    lr: 1.0e-3
    # TAE's global gamma base alpha (one logit per channel) moves ~lr per Adam step: at 1e-3 it stays
    # near its 0.25 init for the whole budget, so the Gamma curve never outgrows Log; x30 lets it
    # reach its range within the budget as it does in the paper's 30 epochs
    lr_scales: {alpha: {logit: 30}}   # i.e. alpha.logit; override with train.optim.lr_scales.alpha.logit=1
# `tae train-enhancer`: the baselines keep their published optimiser but train on the same budget.
train_enhancer:
  epochs: ${train.epochs}
  batch_size: ${train.batch_size}
  data:
    crop_size: ${train.data.crop_size}
# `tae train-tracker`: LPAT from scratch (no ImageNet AlexNet-BN here), a quarter of its width, every
# layer trained from the first epoch at the head's learning rate, AdamW in the official schedule's shape
# (from scratch, SGD at the official rate learns ~10x slower in the first 100 steps; docs/tracker-training.md).
train_tracker:
  epochs: 16
  batch_size: 16
  loss_groups: 1
  pairs_per_epoch: 256
  num_workers: 0
  cache_frames: 1024
  val_repeats: 4
  network: {backbone_width: 0.25, head_channels: 64, embed_channels: 128}
  backbone: {train_layers: [layer1, layer2, layer3, layer4, layer5], train_epoch: 0}
  optim:
    optimizer: adamw
    lr: 1.0e-3
    decay_biases: false
    warmup_epochs: 1
    lr_scales: {backbone: 1.0}
