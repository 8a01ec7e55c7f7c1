# `tae train-enhancer enhancer=<name>`: train a baseline with its published recipe (docs/reference/baselines-training.md).
# Per key, the first that applies: train_enhancer.<key> (when not null) > the enhancer's training_recipe
# (when use_recipe) > train.<key> (the shared data, logging and resume settings of `tae train`).
use_recipe: true           # apply the enhancer's published training recipe (training_recipe)
run_name: null       # null: the enhancer's name
out_dir: null        # null: ${paths.models}/<run_name>   ({last,best}.ckpt, mlflow_run_id)
metrics_file: null   # null: ${paths.metrics}/train/<run_name>.json
paired_root: null    # a LOL-layout folder (<root>/low/, <root>/high/, ...) instead of the benchmark's train split
init_weights: null   # start from this checkpoint (e.g. official weights) instead of the seeded initialisation
epochs: null               # null: the recipe's, else train.epochs
steps: null          # iterations (RUAS's recipe gives steps, not epochs); with epochs, whichever comes first
batch_size: null           # null: the recipe's, else train.batch_size
data:                # any train.data key
  sample_mode: null  # search_crop | full_frame | random_crop
  crop_size: null          # null: the recipe's, else train.data.crop_size
optim:               # any train.optim / OptimConfig key
  optimizer: null
  lr: null
  weight_decay: null
  grad_clip: null
  scheduler: null
