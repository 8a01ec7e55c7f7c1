# @package _global_
# Table 4: one output folder per λloc, e.g. `tae train -m experiment=lambda_loc model.lambda_loc=0,0.5,1.0,1.5,2.0`.
train:
  run_name: tae_lloc${model.lambda_loc}
  metrics_file: ${paths.metrics}/train_tae_lloc${model.lambda_loc}.json
