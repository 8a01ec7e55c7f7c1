# Lightning Trainer options (any extra key is passed through, e.g. +trainer.limit_train_batches=2).
accelerator: cpu
devices: 1
num_nodes: 1
strategy: auto
precision: 32-true
deterministic: true
enable_progress_bar: true
