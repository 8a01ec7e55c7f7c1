# @package _global_
# Table 3, +TA: objectness branch + L_loc, Gamma curve only.
model:
  target_aware: true
  multi_curve: false
train:
  run_name: tae_ta
  metrics_file: ${paths.metrics}/train_tae_ta.json
