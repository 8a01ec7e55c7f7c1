accelerator: gpu
devices: 1
num_nodes: 1
strategy: auto
precision: 32-true   # TAE computes pow/log of small values: keep fp32
deterministic: warn  # bilinear upsampling has no deterministic CUDA backward
enable_progress_bar: true
