# @package _global_
# Table 3, Baseline: HighlightNet-like single gamma (no objectness branch, no L_loc, no GPP).
model:
  target_aware: false
  multi_curve: false
train:
  run_name: tae_baseline
  metrics_file: ${paths.metrics}/train_tae_baseline.json
