# @package _global_
# Sweeps submitted as SLURM jobs through submitit (`tae train -m launcher=submitit trainer=gpu ...`).
# One job per sweep point; for multi-GPU jobs set tasks_per_node = gpus_per_node so Lightning DDP
# picks up the SLURM environment (set trainer.devices to gpus_per_node and trainer=ddp).
defaults:
  - override /hydra/launcher: submitit_slurm
hydra:
  launcher:
    timeout_min: 720
    nodes: 1
    gpus_per_node: 1
    tasks_per_node: 1
    cpus_per_task: 8
    mem_gb: 64
    partition: null
    array_parallelism: 16
    submitit_folder: multirun/submitit/%j
