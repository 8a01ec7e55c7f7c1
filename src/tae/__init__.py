"""tae: reproducible experiment pipeline for TAE (Target-Aware Enhancer) night-time UAV tracking."""

__version__ = "0.1.0"
