# `tae train-tracker tracker=<name>`: train a tracker network with its official recipe (docs/trackers.md).
# These are the official LPAT values (experiments/config.yaml over pysot/core/config.py, tools/train.py);
# `budget=cpu` shrinks the network and the schedule.
benchmark: null          # null: ${dataset.name} when a dataset group is selected, else nightsynth
index: null              # null: ${paths.prepared}/<benchmark>/index.json
split: train             # split of the prepared benchmark the pairs come from
frames: high             # high: NightSynth's daylight rendering of the frames | low: the benchmark's own frames
run_name: null           # null: the tracker's name (MLflow run name and models/ folder name)
out_dir: null            # null: ${paths.models}/<run_name>   ({last,best}.ckpt, mlflow_run_id)
metrics_file: null       # null: ${paths.metrics}/train/<run_name>.json
epochs: 70               # TRAIN.EPOCH
steps: null              # optimiser steps; with epochs, whichever comes first
batch_size: 32           # TRAIN.BATCH_SIZE (over all GPUs)
loss_groups: 2           # TRAIN.NUM_GPU: nn.DataParallel computed forward and loss per half batch
pairs_per_epoch: 600000  # DATASET.VIDEOS_PER_EPOCH
val_fraction: 0.1        # held-out sequences of the split (validation pairs, the same every epoch)
val_repeats: 8           # validation pairs per held-out sequence
num_workers: 2           # DataLoader worker processes (0: in this process)
cache_frames: 0          # decoded frames kept per worker
seed: ${seed}            # initial weights, pair sampling and the train/val split
resume: ${resume}        # continue from ${out_dir}/last.ckpt
grid_samples: 0          # (image grids are an enhancer's; trackers log none)
mlflow:
  enabled: true
  experiment: tae
network:                 # size of the network (null: the official value, tae.trackers.<name>.architecture)
  backbone_width: null   # AlexNet channel multiplier (official 1.0)
  head_channels: null    # LPAT head width (official 192; a multiple of 32)
  embed_channels: null   # LPAT correction-path width (official 512)
backbone:
  weights: null          # ImageNet AlexNet-BN state dict (pysot pretrained_models/alexnet-bn.pth)
  train_layers: [layer3, layer4, layer5]   # BACKBONE.TRAIN_LAYERS (the others never train)
  train_epoch: 10        # BACKBONE.TRAIN_EPOCH: the backbone is frozen before this epoch
pairs:                   # tae.training.pairs.PairConfig
  exemplar_size: 127     # TRAIN.EXEMPLAR_SIZE
  search_size: 287       # TRAIN.SEARCH_SIZE
  crop_size: 511         # pysot's crop511 preprocessing
  context_amount: 0.5
  frame_range: 50        # DATASET.GOT.FRAME_RANGE: search frame within this many frames of the template
  neg: 0.05              # DATASET.NEG: share of negative pairs
  gray: 0.0              # DATASET.GRAY
  template: {shift: 4, scale: 0.05, blur: 0.0, flip: 0.0, color: 1.0}    # DATASET.TEMPLATE
  search: {shift: 64, scale: 0.18, blur: 0.2, flip: 0.0, color: 1.0}     # DATASET.SEARCH
optim:                   # tae.training.module.OptimConfig
  optimizer: sgd
  lr: 0.005              # TRAIN.BASE_LR
  momentum: 0.9          # TRAIN.MOMENTUM
  weight_decay: 1.0e-4   # TRAIN.WEIGHT_DECAY (every parameter)
  decay_biases: true
  grad_clip: 10.0        # TRAIN.GRAD_CLIP (norm over all parameters)
  scheduler: warmup_log  # TRAIN.LR_WARMUP (step) then TRAIN.LR (log)
  warmup_epochs: 5       # TRAIN.LR_WARMUP.EPOCH
  warmup_lr: [0.005, 0.01]   # TRAIN.LR_WARMUP.KWARGS start_lr, end_lr
  log_lr: [0.01, 0.0001]     # TRAIN.LR.KWARGS start_lr, end_lr
  lr_scales: {backbone: 0.1}   # BACKBONE.LAYERS_LR
loss:                    # tae.training.lpat.LPATTraining
  quirks: true           # the official label and loss quirks (docs/trackers.md)
  loc_weight: 2.0        # TRAIN.LOC_WEIGHT
  cls_weight: 1.0        # TRAIN.CLS_WEIGHT
  w3: 1.0                # TRAIN.w3 (IoU loss)
  w4: 1.0                # TRAIN.w4 (cls2 cross-entropy)
  w5: 1.0                # TRAIN.w5 (cls3 BCE)
