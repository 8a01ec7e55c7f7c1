# Multi-GPU DDP (one node, or SLURM with `srun`: devices = --ntasks-per-node, num_nodes = --nodes).
# Never under `tae train -m` (the child ranks rerun the sweep): use trainer=ddp_spawn there.
defaults:
  - gpu
  - _self_
devices: -1
strategy: ddp
sync_batchnorm: true
