# `tae train`: which benchmark, how samples are cut, optimiser, schedule, outputs.
benchmark: null          # null: ${dataset.name} when a dataset group is selected, else nightsynth
index: null              # null: ${paths.prepared}/<benchmark>/index.json
split: train               # split of the prepared benchmark the crops come from
run_name: tae              # MLflow run name and models/ folder name
out_dir: ${paths.models}/${train.run_name}     # {last,best}.ckpt, mlflow_run_id
metrics_file: ${paths.metrics}/train.json  # final losses and validation metrics (JSON)
epochs: 30                 # passes over samples_per_epoch crops
batch_size: 16             # crops per optimiser step
num_workers: 2             # DataLoader worker processes (0: in this process)
seed: ${seed}              # initial weights, crop sampling and the train/val split
resume: ${resume}        # `tae train resume=true` continues from ${train.out_dir}/last.ckpt
grid_samples: 4          # validation crops in the per-epoch MLflow image grid
mlflow:
  enabled: true            # log parameters, per-epoch losses and image grids to MLflow
  experiment: tae          # MLflow experiment the run goes to
data:
  sample_mode: search_crop   # search_crop | full_frame
  crop_size: 256           # side of the square training crop (pixels)
  context: 2.2598425196850394  # 287 / 127, the pysot search/exemplar ratio
  scale_jitter: 0.2        # crop side times exp(U(-j, j))
  shift_jitter: 0.25       # crop centre shifted by U(-j, j) x crop side
  hflip: 0.5               # probability of a horizontal flip
  frame_stride: 5          # every n-th frame of a sequence is a sample
  val_fraction: 0.1          # held-out sequences of the train split
  val_frame_stride: 10     # every n-th frame of the held-out sequences is validated
  samples_per_epoch: null    # null: every frame_stride-th frame once per epoch
  cache_frames: 0            # decoded frames kept per worker (pays when the split is small)
crop_metrics:              # after training: the enhancer's diagnostics (TAG, noise, IoU, weights) on fixed
  split: test              # crops of this split (metrics file `test.tag`, MLflow `test/tag`); null: skip
  frame_stride: 10
optim:
  optimizer: adamw         # adam | adamw | sgd
  lr: 1.0e-4               # learning rate
  weight_decay: 1.0e-4     # decoupled for adamw, L2 for adam and sgd
  grad_clip: 0.1           # gradient norm clip (0 or null: none)
  lr_scales: {}            # {parameter-name prefix: factor}: those parameters train at factor x lr
