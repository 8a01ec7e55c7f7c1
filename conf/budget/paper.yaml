# @package _global_
# The paper's settings (§3.1): the conf/ defaults as they are (AdamW 1e-4, batch 16, 30 epochs, 256²).
# Use with real data on a GPU: `tae compose budget=paper trainer=gpu dataset=darksot ...`.
