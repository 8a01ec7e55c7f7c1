"""ONNX export of TAE: onnxruntime matches PyTorch to 1e-4; the `tae export` stage."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from tae.enhancers import load_enhancer
from tae.enhancers.tae import variant_options
from tae.enhancers.export import export_onnx, onnx_max_error

REPO = Path(__file__).resolve().parents[1]
torch.set_num_threads(1)


@pytest.mark.parametrize("variant,size,options", [("ta_mc", (72, 90), {}), ("baseline", (48, 64), {}),
                                                  ("ta_mc", (72, 96), {"feature_scale": 2})])
def test_onnx_matches_pytorch(tmp_path, variant, size, options):
    torch.manual_seed(1)
    model = load_enhancer("tae", **variant_options(variant), **options)
    with torch.no_grad():  # move off the init so the GPP weights are not uniform
        for p in model.parameters():
            p.add_(0.05 * torch.randn_like(p))
    path = export_onnx(model, tmp_path / "tae.onnx", *size, dynamic=True)
    x = torch.rand(2, 3, *size) * 0.3
    assert onnx_max_error(model, path, x) <= 1e-4


def test_export_stage_from_a_checkpoint(tmp_path, capsys):
    from tae.stages import export
    from tae.stages.config import compose

    model = load_enhancer("tae")
    ckpt = tmp_path / "best.ckpt"
    torch.save({"state_dict": {f"enhancer.{k}": v for k, v in model.state_dict().items()}}, ckpt)
    cfg = compose(
        [f"export.checkpoint={ckpt}", f"export.output={tmp_path}/out/tae.onnx", "export.height=40", "export.width=56"],
        config_path=REPO / "conf",
    )
    error = export.run(cfg)
    assert (tmp_path / "out" / "tae.onnx").is_file() and error <= 1e-4
    assert "max |onnxruntime - pytorch|" in capsys.readouterr().out
