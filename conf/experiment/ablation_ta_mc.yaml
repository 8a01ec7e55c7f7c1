# @package _global_
# Table 3, +TA+MC: the full TAE (the model defaults), trained into its own folder.
model:
  target_aware: true
  multi_curve: true
train:
  run_name: tae_ta_mc
  metrics_file: ${paths.metrics}/train_tae_ta_mc.json
