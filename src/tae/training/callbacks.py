"""Lightning callbacks: the per-epoch image grid logged to MLflow."""

from __future__ import annotations

import tempfile
from pathlib import Path

import lightning as L
import numpy as np
import torch

from tae.data import write_frame


def image_grid(inputs: torch.Tensor, maps: dict[str, torch.Tensor]) -> np.ndarray:
    """Rows of ``input | map_1 | map_2 | ...`` (1-channel maps shown grey) as RGB uint8."""
    columns = [inputs] + [m.expand(-1, 3, -1, -1) if m.shape[1] == 1 else m for m in maps.values()]
    rows = torch.cat([torch.cat(list(col), dim=-1) for col in zip(*[c.unbind(0) for c in columns])], dim=-2)
    return (rows.clamp(0, 1).permute(1, 2, 0).cpu().numpy() * 255.0 + 0.5).astype(np.uint8)


class ImageGridLogger(L.Callback):
    """After every validation epoch, log ``grids/epoch_<NNN>.png`` for a fixed set of crops.

    Columns are the input and the enhancer's ``visualise(x)`` maps (TAE: enhanced, O, M), or
    just the enhanced image for enhancers without that hook. ``samples`` is a batch of inputs.
    """

    def __init__(self, samples: torch.Tensor) -> None:
        self.samples = samples

    def on_validation_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.sanity_checking or not trainer.is_global_zero or len(self.samples) == 0:
            return
        enhancer = pl_module.enhancer
        x = self.samples.to(pl_module.device)
        with torch.no_grad():
            hook = getattr(enhancer, "visualise", None)
            maps = hook(x) if hook is not None else {"enhanced": enhancer(x)}
        grid = image_grid(x, maps)
        name = f"epoch_{trainer.current_epoch:03d}.png"
        for logger in trainer.loggers:
            log_artifact = getattr(logger.experiment, "log_artifact", None)
            run_id = getattr(logger, "run_id", None)
            if log_artifact is None or run_id is None:
                continue
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / name
                write_frame(path, grid)
                log_artifact(run_id, str(path), artifact_path="grids")
