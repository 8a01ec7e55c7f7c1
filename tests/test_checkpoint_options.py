import pytest
import torch

from tae.enhancers import load_enhancer
from tae.nn.checkpoints import CheckpointError


def _checkpoint(tmp_path, options):
    trained = load_enhancer("tae", **options)
    path = tmp_path / "best.ckpt"
    torch.save({"state_dict": {f"enhancer.{k}": v for k, v in trained.state_dict().items()},
                "hyper_parameters": {"model": {"_target_": "tae.enhancers.load_enhancer", "name": "tae", "weights": None,
                                               "options_from_checkpoint": True,
                                               **options}}}, path)
    return trained, path


def test_options_come_from_our_checkpoint(tmp_path):
    trained, path = _checkpoint(tmp_path, {"target_aware": False, "multi_curve": False})
    with pytest.raises(CheckpointError, match="unexpected keys|missing keys"):
        load_enhancer("tae", weights=path)  # the default (full TAE) architecture does not fit
    loaded = load_enhancer("tae", weights=path, options_from_checkpoint=True)
    assert loaded.param_count == trained.param_count == 14_951  # the Baseline is HighlightNet
    x = torch.rand(1, 3, 40, 56)
    torch.testing.assert_close(loaded(x), trained.eval()(x))


def test_foreign_checkpoints_are_refused_clearly(tmp_path):
    path = tmp_path / "plain.pt"
    torch.save(load_enhancer("tae").state_dict(), path)
    with pytest.raises(CheckpointError, match="not a checkpoint written by `tae train`"):
        load_enhancer("tae", weights=path, options_from_checkpoint=True)
    _, ours = _checkpoint(tmp_path, {})
    with pytest.raises(CheckpointError, match="trained for enhancer 'tae', not 'zero_dce_pp'"):
        load_enhancer("zero_dce_pp", weights=ours, options_from_checkpoint=True)
