seed: 0
resume: false
mlflow:
  enabled: true
paths:
  data: data
  prepared: data/prepared
  models: models
  results: results
  metrics: metrics
  reports: reports
  plots: plots
  code: ../..
dataset:
  name: synth
  format: nightsynth
  root: data/synth/default
  preset: default
  seed: 0
  n_jobs: 2
model:
  _target_: tae.enhancers.load_enhancer
  name: tae
  weights: null
  backbone: highlightnet
  target_aware: true
  multi_curve: true
  seed: 0
  features_init: kaiming
  enc_channels:
  - 16
  - 32
  - 48
  - 64
  - 64
  decoder_channels: 32
  feat_channels: 16
  mask_hidden: 8
  mask_stride: 2
  mask_floor: 0.0
  feature_scale: 1
  objectness_pool: 4
  objectness_width: 32
  objectness_dilations:
  - 1
  - 2
  - 4
  objectness_norm: true
  objectness_rgb: true
  alpha_range:
  - 0.2
  - 0.3
  alpha_init: 0.25
  gamma_eps: 0.001
  log_k: 10.0
  sig_k: 10.0
  sig_center: 0.5
  gpp_input: 64
  gpp_bias_init: null
  gpp_temperature: 1.0
  gpp_max_weight: 0.9
  lambda_loc: 1.0
  lambda_exp: 1.0
  lambda_col: 0.2
  lambda_tv: 0.1
  lambda_spa: 0.0
  exp_patch: 16
  exp_level: 0.6
  tv_on: mask
  mask_gating: objectness
  fusion: mask_weighted
  objectness_prior: 0.01
trainer:
  accelerator: cpu
  devices: 1
  num_nodes: 1
  strategy: auto
  precision: 32-true
  deterministic: true
  enable_progress_bar: true
train:
  benchmark: null
  index: null
  split: train
  run_name: tae
  out_dir: models/tae
  metrics_file: metrics/train.json
  epochs: 16
  batch_size: 4
  num_workers: 0
  seed: 0
  resume: false
  grid_samples: 4
  mlflow:
    enabled: true
    experiment: tae
  data:
    sample_mode: search_crop
    crop_size: 128
    context: 2.2598425196850394
    scale_jitter: 0.2
    shift_jitter: 0.25
    hflip: 0.5
    frame_stride: 2
    val_fraction: 0.1
    val_frame_stride: 4
    samples_per_epoch: 96
    cache_frames: 256
  crop_metrics:
    split: test
    frame_stride: 10
  optim:
    optimizer: adamw
    lr: 0.001
    weight_decay: 0.0001
    grad_clip: 0.1
    lr_scales:
      alpha:
        logit: 30
train_enhancer:
  use_recipe: true
  run_name: null
  out_dir: null
  metrics_file: null
  paired_root: null
  init_weights: null
  epochs: 16
  steps: null
  batch_size: 4
  data:
    sample_mode: null
    crop_size: 128
  optim:
    optimizer: null
    lr: null
    weight_decay: null
    grad_clip: null
    scheduler: null
train_tracker:
  benchmark: null
  index: null
  split: train
  frames: high
  run_name: null
  out_dir: null
  metrics_file: null
  epochs: 16
  steps: null
  batch_size: 16
  loss_groups: 1
  pairs_per_epoch: 256
  val_fraction: 0.1
  val_repeats: 4
  num_workers: 0
  cache_frames: 1024
  seed: 0
  resume: false
  grid_samples: 0
  mlflow:
    enabled: true
    experiment: tae
  network:
    backbone_width: 0.25
    head_channels: 64
    embed_channels: 128
  backbone:
    weights: null
    train_layers:
    - layer1
    - layer2
    - layer3
    - layer4
    - layer5
    train_epoch: 0
  pairs:
    exemplar_size: 127
    search_size: 287
    crop_size: 511
    context_amount: 0.5
    frame_range: 50
    neg: 0.05
    gray: 0.0
    template:
      shift: 4
      scale: 0.05
      blur: 0.0
      flip: 0.0
      color: 1.0
    search:
      shift: 64
      scale: 0.18
      blur: 0.2
      flip: 0.0
      color: 1.0
  optim:
    optimizer: adamw
    lr: 0.001
    momentum: 0.9
    weight_decay: 0.0001
    decay_biases: false
    grad_clip: 10.0
    scheduler: warmup_log
    warmup_epochs: 1
    warmup_lr:
    - 0.005
    - 0.01
    log_lr:
    - 0.01
    - 0.0001
    lr_scales:
      backbone: 1.0
  loss:
    quirks: true
    loc_weight: 2.0
    cls_weight: 1.0
    w3: 1.0
    w4: 1.0
    w5: 1.0
export:
  checkpoint: models/tae/last.ckpt
  output: models/tae/tae.onnx
  height: 288
  width: 288
  dynamic: false
  opset: 17
  check: true
  tolerance: 0.0001
enhancer:
  _target_: tae.enhancers.load_enhancer
  name: none
  weights: null
tracker:
  _target_: tae.trackers.make_tracker
  name: csrt
  api: legacy
  seed: 0
track:
  mode: auto
  enhance_at: auto
  search_region:
    crop_size: 128
    context: 2.2598425196850394
    outside: keep
  split: test
  frames: low
  sequences: null
  n_jobs: 2
  isolate: true
  torch_threads: null
  runtime: torch
  onnx_cache: models/onnx_cache
  device: cpu
  channel_order: rgb
  diagnostics: true
  diagnostics_every: 1
  force: false
  label: null
  mlflow: true
enhance:
  split: test
  sequences: null
  n_jobs: 2
  isolate: true
  torch_threads: null
  runtime: torch
  onnx_cache: models/onnx_cache
  device: cpu
  channel_order: rgb
  batch_size: 1
  force: false
  label: null
  mlflow: true
evaluation:
  protocol: v4r
  rules: {}
  split: test
  n_bootstrap: 1000
  seed: 0
report:
  labels:
    none: ''
    gamma: Gamma
    he: HE
    clahe: CLAHE
    zero_dce_pp: Zero-DCE++
    ruas: RUAS
    pairlie: PairLIE
    sci: SCI
    ldenhancer: LDEnhancer
    sct: SCT
    darklighter: DarkLighter
    highlightnet: HighlightNet
    hvi_cidnet: HVI-CIDNet
    darkir: DarkIR
    tae: TAE
    tae_baseline: HighlightNet
    clean: daylight
  tracker_labels:
    static: Static box
    lpat: LPAT
    kcf: KCF
    csrt: CSRT
    mosse: MOSSE
    medianflow: MedianFlow
    tld: TLD
    boosting: Boosting
    mil: MIL
  tables:
  - name: table2
    layout: enhancer_rows
    enhancers:
    - ruas
    - pairlie
    - sci
    - ldenhancer
    - sct
    - darklighter
    - highlightnet
    - hvi_cidnet
    - darkir
    - tae
    metrics:
    - auc
    - norm_precision
    row_header: Method
    caption: Enhancers in front of one tracker (Δ in points against the tracker alone).
  clean_table:
    name: clean
    layout: tracker_pairs
    enhancer: clean
    caption: Each tracker on the night test frames and on NightSynth's daylight rendering
      of the same frames (+daylight); Δ = daylight − night, what night costs.
  figures:
    enhancer: tae
    tracker: null
    qualitative:
      sequences: 3
      frames: 4
      display_gamma: 0.5
datasets:
  synth:
    name: synth
    format: nightsynth
    root: data/prepared/synth/frames
    preset: default
    seed: 0
    n_jobs: 2
  darksot:
    name: darksot
    format: darksot
    root: data/raw/DarkSOT
    frames: data_seq/{seq}
    annotation: anno/{seq}.txt
    annotation_format: xywh
    object_id: null
    first_frame: 0
    attributes: null
    attribute_names:
    - ARC
    - BC
    - CR
    - TFD
    - FOC
    - IV
    - LR
    - OV
    - POC
    - SOB
    - SV
    - AV
    splits: null
    categories: null
    category_pattern: null
    check_published_counts: true
    sequences: null
  uavdark135:
    name: uavdark135
    format: uavdark135
    root: data/raw/UAVDark135
    sequences: null
  darktrack2021:
    name: darktrack2021
    format: darktrack2021
    root: data/raw/DarkTrack2021
    sequences: null
    category_pattern: ^([a-z]+)_\d+$
  nat2021:
    name: nat2021
    format: nat2021
    root: data/raw/NAT2021
    sequences: null
  nat2021l:
    name: nat2021l
    format: nat2021l
    root: data/raw/NAT2021
    sequences: null
  uav123:
    name: uav123
    format: sequence_folders
    root: data/raw/UAV123
    attribute_names:
    - SV
    - ARC
    - LR
    - FM
    - FOC
    - POC
    - OV
    - BC
    - IV
    - VC
    - CM
    - SOB
    default_split: test
    sequences: null
  otb:
    name: otb
    format: sequence_folders
    root: data/raw/OTB100
    default_split: test
    sequences: null
  got10k:
    name: got10k
    format: got10k
    root: data/raw/GOT-10k
    subsets:
    - train
    - val
    sequences: null
    check_published_counts: true
  stills:
    name: stills
    format: stills
    root: ../shared/data/night_frames
    annotation_format: csv
    images: .
    annotations: boxes.csv
    object: largest
    category_pattern: ^DJI_\d+_([a-z]+)_\d+$
    output: data/stills/default
    preset: default
    seed: 0
    n_jobs: 2
enhancers:
  none:
    _target_: tae.enhancers.load_enhancer
    name: none
    weights: null
  gamma:
    _target_: tae.enhancers.load_enhancer
    name: gamma
    weights: null
    gamma: 0.5
  he:
    _target_: tae.enhancers.load_enhancer
    name: he
    weights: null
  clahe:
    _target_: tae.enhancers.load_enhancer
    name: clahe
    weights: null
    clip_limit: 2.0
    tile_grid: 8
    space: lab
  zero_dce_pp:
    _target_: tae.enhancers.load_enhancer
    name: zero_dce_pp
    weights: models/zero_dce_pp/last.ckpt
    scale_factor: 12
    train_scale_factor: 1
    options_from_checkpoint: true
  ruas:
    _target_: tae.enhancers.load_enhancer
    name: ruas
    weights: models/ruas/last.ckpt
    variant: lol
    ycbcr_quirk: true
    options_from_checkpoint: true
  pairlie:
    _target_: tae.enhancers.load_enhancer
    name: pairlie
    weights: models/pairlie/last.ckpt
    exponent: 0.2
    options_from_checkpoint: true
  sci:
    _target_: tae.enhancers.load_enhancer
    name: sci
    weights: models/sci/last.ckpt
    stages: 3
    ycbcr_quirk: true
    options_from_checkpoint: true
  ldenhancer:
    _target_: tae.enhancers.load_enhancer
    name: ldenhancer
    weights: models/ldenhancer/last.ckpt
    pad_multiple: 16
    seed: 0
    options_from_checkpoint: true
  sct:
    _target_: tae.enhancers.load_enhancer
    name: sct
    weights: models/sct/last.ckpt
    perceptual_weights: null
    perceptual_seed: 0
    options_from_checkpoint: true
  darklighter:
    _target_: tae.enhancers.load_enhancer
    name: darklighter
    weights: models/darklighter/last.ckpt
    perceptual: structure
    vgg16_weights: null
    structure_weight: 1.0
    seed: 0
    options_from_checkpoint: true
  highlightnet:
    _target_: tae.enhancers.load_enhancer
    name: highlightnet
    weights: models/highlightnet/last.ckpt
    fix_global_grad: false
    seed: 0
    options_from_checkpoint: true
  hvi_cidnet:
    _target_: tae.enhancers.load_enhancer
    name: hvi_cidnet
    weights: models/hvi_cidnet/last.ckpt
    gated: false
    alpha_s: 1.3
    gated2: true
    alpha: 1.0
    gamma: 1.0
    hvi_weight: 1.0
    train_gamma_range: null
    train_seed: 0
    perceptual_weights: null
    perceptual_seed: 0
    options_from_checkpoint: true
  darkir:
    _target_: tae.enhancers.load_enhancer
    name: darkir
    weights: models/darkir/last.ckpt
    width: 32
    resize_large: false
    perceptual_weights: null
    perceptual_seed: 0
    frequency_weight: 0.0
    side_loss_weight: 0.0
    options_from_checkpoint: true
  tae:
    _target_: tae.enhancers.load_enhancer
    name: tae
    weights: models/tae/last.ckpt
    options_from_checkpoint: true
  tae_baseline:
    _target_: tae.enhancers.load_enhancer
    name: tae
    weights: models/tae_baseline/last.ckpt
    options_from_checkpoint: true
trackers:
  static:
    _target_: tae.trackers.make_tracker
    name: static
  kcf:
    _target_: tae.trackers.make_tracker
    name: kcf
    api: legacy
    seed: 0
  csrt:
    _target_: tae.trackers.make_tracker
    name: csrt
    api: legacy
    seed: 0
  mosse:
    _target_: tae.trackers.make_tracker
    name: mosse
    api: legacy
    seed: 0
  medianflow:
    _target_: tae.trackers.make_tracker
    name: medianflow
    api: legacy
    seed: 0
  mil:
    _target_: tae.trackers.make_tracker
    name: mil
    api: legacy
    seed: 0
  tld:
    _target_: tae.trackers.make_tracker
    name: tld
    api: legacy
    seed: 0
  boosting:
    _target_: tae.trackers.make_tracker
    name: boosting
    api: legacy
    seed: 0
  lpat:
    _target_: tae.trackers.make_tracker
    name: lpat
    weights: models/lpat/last.ckpt
    device: cpu
    options_from_checkpoint: true
    backbone_width: null
    head_channels: null
    embed_channels: null
    exemplar_size: 127
    instance_size: 287
    context_amount: 0.5
    stride: 16
    score_size: 11
    search_size: 287
    penalty_k: 0.385
    window_influence: 0.205
    lr: 0.285
    w2: 1.0
    w3: 1.0
  siamapn_pp:
    _target_: tae.trackers.make_tracker
    name: siamapn_pp
    weights: null
    device: cpu
    exemplar_size: 127
    instance_size: 287
    context_amount: 0.5
    stride: 8
    penalty_k: 0.079
    window_influence: 0.44
    lr: 0.31
    w1: 1.2
    w2: 1.3
    w3: 1.1
  prl:
    _target_: tae.trackers.make_tracker
    name: prl
    weights: null
    device: cpu
    exemplar_size: 127
    instance_size: 287
    context_amount: 0.5
    stride: 16
    score_size: 11
    search_size: 287
    penalty_k: 0.08
    window_influence: 0.42
    lr: 0.3
    w2: 1.0
    w3: 1.0
  ostrack:
    _target_: tae.trackers.make_tracker
    name: ostrack
    weights: null
    config: 256
    device: cpu
    search_factor: null
    template_factor: 2.0
  ortrack:
    _target_: tae.trackers.make_tracker
    name: ortrack
    weights: null
    variant: deit
    attention: manual
    device: cpu
    search_factor: 4.0
    template_factor: 2.0
  avtrack:
    _target_: tae.trackers.make_tracker
    name: avtrack
    weights: null
    attention: manual
    device: cpu
    search_factor: 4.0
    template_factor: 2.0
models:
  tae_baseline:
    _target_: tae.enhancers.load_enhancer
    name: tae
    weights: null
    backbone: highlightnet
    target_aware: false
    multi_curve: false
    seed: 0
    features_init: kaiming
    enc_channels:
    - 16
    - 32
    - 48
    - 64
    - 64
    decoder_channels: 32
    feat_channels: 16
    mask_hidden: 8
    mask_stride: 2
    mask_floor: 0.0
    feature_scale: 1
    objectness_pool: 4
    objectness_width: 32
    objectness_dilations:
    - 1
    - 2
    - 4
    objectness_norm: true
    objectness_rgb: true
    alpha_range:
    - 0.2
    - 0.3
    alpha_init: 0.25
    gamma_eps: 0.001
    log_k: 10.0
    sig_k: 10.0
    sig_center: 0.5
    gpp_input: 64
    gpp_bias_init: null
    gpp_temperature: 1.0
    gpp_max_weight: 0.9
    lambda_loc: 1.0
    lambda_exp: 1.0
    lambda_col: 0.2
    lambda_tv: 0.1
    lambda_spa: 0.0
    exp_patch: 16
    exp_level: 0.6
    tv_on: mask
    mask_gating: objectness
    fusion: mask_weighted
    objectness_prior: 0.01
  tae:
    _target_: tae.enhancers.load_enhancer
    name: tae
    weights: null
    backbone: highlightnet
    target_aware: true
    multi_curve: true
    seed: 0
    features_init: kaiming
    enc_channels:
    - 16
    - 32
    - 48
    - 64
    - 64
    decoder_channels: 32
    feat_channels: 16
    mask_hidden: 8
    mask_stride: 2
    mask_floor: 0.0
    feature_scale: 1
    objectness_pool: 4
    objectness_width: 32
    objectness_dilations:
    - 1
    - 2
    - 4
    objectness_norm: true
    objectness_rgb: true
    alpha_range:
    - 0.2
    - 0.3
    alpha_init: 0.25
    gamma_eps: 0.001
    log_k: 10.0
    sig_k: 10.0
    sig_center: 0.5
    gpp_input: 64
    gpp_bias_init: null
    gpp_temperature: 1.0
    gpp_max_weight: 0.9
    lambda_loc: 1.0
    lambda_exp: 1.0
    lambda_col: 0.2
    lambda_tv: 0.1
    lambda_spa: 0.0
    exp_patch: 16
    exp_level: 0.6
    tv_on: mask
    mask_gating: objectness
    fusion: mask_weighted
    objectness_prior: 0.01
pipeline:
  benchmarks:
  - synth
  train_benchmark: synth
  models:
  - tae
  trained_enhancers:
  - ruas
  - pairlie
  - sci
  - ldenhancer
  - sct
  - darklighter
  - highlightnet
  - hvi_cidnet
  - darkir
  enhancers:
  - ruas
  - pairlie
  - sci
  - ldenhancer
  - sct
  - darklighter
  - highlightnet
  - hvi_cidnet
  - darkir
  - tae
  baseline_enhancer: none
  trackers:
  - lpat
  - csrt
  trained_trackers:
  - lpat
  reference_tracker: static
  clean_benchmarks:
  - synth
  trained_in_use:
  - ruas
  - pairlie
  - sci
  - ldenhancer
  - sct
  - darklighter
  - highlightnet
  - hvi_cidnet
  - darkir
  - tae
  untrained_in_use: []
  trained_trackers_in_use:
  - lpat
  untrained_trackers_in_use:
  - csrt
  clean_in_use:
  - synth
cluster:
  executor: slurm
  pipeline: .
  targets: []
  jobs: 0
  submit_jobs: 1
  folder: .cluster/%j
  poll_s: 2.0
  check_shared: true
  setup: []
  mlflow:
    server: auto
    host: 127.0.0.1
    port: 0
  resources:
    train:
      match:
      - train*
      gpus: 1
      cpus: 8
      mem_gb: 32
      time_min: 720
    enhance:
      match:
      - enhance*
      gpus: 1
      cpus: 4
      mem_gb: 16
      time_min: 120
    track:
      match:
      - track*
      gpus: 1
      cpus: 4
      mem_gb: 16
      time_min: 240
    prepare:
      match:
      - prepare*
      gpus: 0
      cpus: 4
      mem_gb: 16
      time_min: 120
    report:
      match:
      - evaluate*
      - report*
      where: submit
    default:
      where: cluster
      gpus: 0
      cpus: 2
      mem_gb: 8
      time_min: 120
      partition: null
      slurm: {}
