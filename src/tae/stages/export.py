"""Export a trained TAE checkpoint to ONNX and check it against PyTorch with onnxruntime."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from tae.stages.train import build_enhancer

CONFIG_GROUPS = ("export", "model", "experiment")
EXAMPLES = (
    "tae export  # models/tae/last.ckpt -> models/tae/tae.onnx",
    "tae export export.checkpoint=models/tae_ta/last.ckpt export.output=models/tae_ta/tae.onnx",
    "tae export export.height=720 export.width=1280 export.check=false",
)


def run(cfg: DictConfig) -> float | None:
    """Write ``export.output`` from ``export.checkpoint`` (model options from ``cfg.model``)."""
    import torch

    from tae.enhancers.export import export_onnx, onnx_max_error

    ecfg = cfg.export
    model_cfg = OmegaConf.merge(cfg.model, {"weights": ecfg.checkpoint})
    enhancer = build_enhancer(model_cfg).eval()
    path = export_onnx(enhancer, ecfg.output, int(ecfg.height), int(ecfg.width), bool(ecfg.dynamic), int(ecfg.opset))
    print(f"tae export: wrote {path}")
    if not ecfg.check:
        return None
    x = torch.rand(1, 3, int(ecfg.height), int(ecfg.width), generator=torch.Generator().manual_seed(0))
    error = onnx_max_error(enhancer, path, x)
    print(f"tae export: max |onnxruntime - pytorch| = {error:.3g} (tolerance {ecfg.tolerance})")
    if error > float(ecfg.tolerance):
        raise SystemExit(f"tae export: {path} differs from PyTorch by {error:.3g} > {ecfg.tolerance}")
    return error


def main(argv: list[str]) -> int:
    from tae.stages.command import stage_main

    return stage_main(run, argv, "export")
