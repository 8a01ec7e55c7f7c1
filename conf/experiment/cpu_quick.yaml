# @package _global_
# A CPU budget of a few minutes (the embedded pipeline): small crops, few samples and epochs.
train:
  epochs: 4
  batch_size: 8
  num_workers: 0
  data:
    crop_size: 128
    frame_stride: 2
    samples_per_epoch: 96
    val_frame_stride: 4
    cache_frames: 256
  optim:
    lr: 1.0e-3
