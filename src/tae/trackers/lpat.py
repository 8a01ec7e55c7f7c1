"""LPAT (Fu et al., IROS 2022): AlexNet + local perception-aware transformer (the paper's "LAPT").

A port of vision4robotics/LPAT (``pysot/models/model_builder.py``, ``pysot/models/utile/utile.py``
(``LOGO``), ``pysot/models/utile/tran.py`` (``loformer``), ``pysot/tracker/lpat_tracker.py``,
``experiments/config.yaml``). Official module names (``backbone``, ``grader.{conv1, conv3, conv2,
convloc, convcls, row_embed, col_embed, transformer, cls1, cls2}``), so the released
``general_model.pth`` loads strictly.

Quirks kept because the released weights were trained with them:

* ``transformer.encoder1.norm`` and ``encoder2.norm`` are one ``LayerNorm`` (the official
  ``loformer`` hands one object to both encoders): both keys are in the checkpoint and, after
  loading, both hold ``encoder2.norm.*`` (loaded last);
* the local-recognition mask is a *float* tensor of 0 (inside the 5x5 window) and 1 (outside)
  given to ``nn.MultiheadAttention`` as ``attn_mask``, so it adds +1 to the logits of distant
  cells rather than masking them;
* the encoder layers' ``norm0`` is never used but is in the checkpoint;
* the local element correction network's batch norms use ``eps=1e-3``.

Tracking: template 127, search 287, 11x11 map, stride 16; the network's ``loc, cls1, cls2``
are returned as ``loc, cls2, cls3`` (official naming); score ``(w2 softmax(cls2) + w3 cls3) / 2``
with w2 = w3 = 1.0 (yaml over the ``config.py`` defaults 1.0 / 1.6), penalty k 0.385, window
0.205, lr 0.285, ``tanh``-coded distances as in PRL-Track.
"""

from __future__ import annotations

from typing import ClassVar

import torch
import torch.nn.functional as F
from torch import nn

from tae.trackers.base import register
from tae.trackers.deep import Checkpoint
from tae.trackers.pysot_common import (
    AlexNet,
    DistanceGridTracker,
    conv_bn_relu,
    replay_pysot,
    xcorr_depthwise,
)


class BNConv(nn.Module):
    """Conv + BatchNorm (eps 1e-3) + ReLU (official ``BN_Conv2d``)."""

    def __init__(self, cin: int, cout: int, kernel: int | tuple[int, int] = 1,
                 padding: int | tuple[int, int] = 0) -> None:
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, kernel, 1, padding, bias=False)
        self.bn = nn.BatchNorm2d(cout, eps=0.001)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(self.bn(self.conv(x)), inplace=True)


class CorrectionNet(nn.Module):
    """Local element correction: a 1x1 branch and a 1x1 → 1x3 → 3x1 branch, projected, plus a
    shortcut (official ``correction_net``)."""

    def __init__(self, cin: int, cout: int, b1: int = 18, b2: int = 24) -> None:  # b1, b2: fixed in the official code
        super().__init__()
        self.branch1 = BNConv(cin, b1)
        self.branch2 = nn.Sequential(BNConv(cin, b2), BNConv(b2, b2, (1, 3), (0, 1)), BNConv(b2, b2, (3, 1), (1, 0)))
        self.conv_linear = nn.Conv2d(b1 + b2, cout, 1, bias=False)
        self.short_cut = nn.Sequential() if cin == cout else \
            nn.Sequential(nn.Conv2d(cin, cout, 1, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.conv_linear(torch.cat((self.branch1(x), self.branch2(x)), 1))
        return F.relu(out + self.short_cut(x))


class LocalEmbed(nn.Module):
    """The correction path of each transformer layer on two concatenated maps (official ``loembed``)."""

    def __init__(self, channels: int = 192, inner: int = 512) -> None:
        super().__init__()
        self.cov_init = BNConv(2 * channels, inner)
        self.loc1 = CorrectionNet(inner, inner)
        self.cov2 = BNConv(inner, channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.cov2(self.loc1(self.cov_init(x)))


def _as_map(seq: torch.Tensor, rows: int, cols: int) -> torch.Tensor:
    """``(S, B, C)`` tokens → ``(B, C, rows, cols)``, the official ``permute(1, 2, 0).view``
    (a channels-last view, so convolutions see the same memory layout as in the official code)."""
    _, b, c = seq.shape
    return seq.permute(1, 2, 0).view(b, c, rows, cols)


def _as_seq(fmap: torch.Tensor) -> torch.Tensor:
    """``(B, C, H, W)`` → ``(H W, B, C)`` tokens."""
    b, c = fmap.shape[:2]
    return fmap.view(b, c, -1).permute(2, 0, 1)


def _paired_map(a: torch.Tensor, b: torch.Tensor, rows: int, cols: int) -> torch.Tensor:
    return torch.cat((_as_map(a, rows, cols), _as_map(b, rows, cols)), 1)


class EncoderLayer(nn.Module):
    """Local-recognition attention: queries from ``src``, keys/values from ``context`` (both through
    depth-wise 3x3 embeddings), feed-forward, and the correction path added before ``norm3``.
    ``dropout`` (official 0.1) acts in training only, where the official layer has it."""

    def __init__(self, d_model: int, nhead: int, dim_feedforward: int, inner: int = 512, dropout: float = 0.1) -> None:
        super().__init__()
        self.self_attn = nn.MultiheadAttention(d_model, nhead, dropout=dropout)
        self.k_emb = nn.Conv2d(d_model, d_model, 3, 1, 1, groups=d_model, bias=False)
        self.q_emb = nn.Conv2d(d_model, d_model, 3, 1, 1, groups=d_model, bias=False)
        self.linear1 = nn.Linear(d_model, dim_feedforward)
        self.linear2 = nn.Linear(dim_feedforward, d_model)
        self.norm0 = nn.LayerNorm(d_model)  # unused in forward; in the checkpoint
        self.norm1 = nn.LayerNorm(d_model)
        self.norm2 = nn.LayerNorm(d_model)
        self.norm3 = nn.LayerNorm(d_model)
        self.dropout, self.dropout1, self.dropout2 = (nn.Dropout(dropout) for _ in range(3))
        self.loc = LocalEmbed(d_model, inner)

    def forward(self, src: torch.Tensor, context: torch.Tensor, pos: torch.Tensor, rows: int, cols: int,
                mask: torch.Tensor) -> torch.Tensor:
        query = _as_seq(self.q_emb(_as_map(src + pos, rows, cols)))
        key = _as_seq(self.k_emb(_as_map(context + pos, rows, cols)))
        attended = self.self_attn(query, key, context, attn_mask=mask)[0]
        local = _as_seq(self.loc(_paired_map(src, context, rows, cols)))
        src = self.norm1(src + self.dropout1(attended))
        src = self.norm2(src + self.dropout2(self.linear2(self.dropout(F.relu(self.linear1(src))))))
        return self.norm3(src + local)


class DecoderLayer(nn.Module):
    """Self-attention, cross-attention to the encoder memory, feed-forward, and the correction path."""

    def __init__(self, d_model: int, nhead: int, dim_feedforward: int, inner: int = 512, dropout: float = 0.1) -> None:
        super().__init__()
        self.self_attn = nn.MultiheadAttention(d_model, nhead, dropout=dropout)
        self.multihead_attn = nn.MultiheadAttention(d_model, nhead, dropout=dropout)
        self.linear1 = nn.Linear(d_model, dim_feedforward)
        self.linear2 = nn.Linear(dim_feedforward, d_model)
        self.loc = LocalEmbed(d_model, inner)
        self.norm1 = nn.LayerNorm(d_model)
        self.norm2 = nn.LayerNorm(d_model)
        self.norm3 = nn.LayerNorm(d_model)
        self.norm4 = nn.LayerNorm(d_model)
        self.dropout, self.dropout1, self.dropout2, self.dropout3 = (nn.Dropout(dropout) for _ in range(4))

    def forward(self, tgt: torch.Tensor, memory: torch.Tensor, pos: torch.Tensor, rows: int, cols: int) -> torch.Tensor:
        tgt = self.norm1(tgt + self.dropout1(self.self_attn(tgt + pos, tgt + pos, tgt)[0]))
        local = _as_seq(self.loc(_paired_map(tgt, memory, rows, cols)))
        tgt = self.norm2(tgt + self.dropout2(self.multihead_attn(tgt + pos, memory + pos, memory)[0]))
        tgt = self.norm3(tgt + self.dropout3(self.linear2(self.dropout(F.relu(self.linear1(tgt))))))
        return self.norm4(tgt + local)


class Stack(nn.Module):
    """Layers then a final ``LayerNorm`` (official ``TransformerEncoder`` / ``TransformerDecoder``)."""

    def __init__(self, layers: list[nn.Module], norm: nn.LayerNorm) -> None:
        super().__init__()
        self.layers = nn.ModuleList(layers)
        self.norm = norm

    def forward(self, x: torch.Tensor, *args: object, **kwargs: object) -> torch.Tensor:
        for layer in self.layers:
            x = layer(x, *args, **kwargs)
        return self.norm(x)


class LocalFormer(nn.Module):
    """Two local-recognition encoders (layer-4 tokens over layer 3, then layer 5 over that memory)
    and one decoder on the corrected layer-5 tokens (official ``loformer``)."""

    def __init__(self, d_model: int = 192, nhead: int = 8, dim_feedforward: int = 768, inner: int = 512,
                 dropout: float = 0.1) -> None:
        super().__init__()
        encoder_norm = nn.LayerNorm(d_model)  # one module for both encoders, as in the official code
        self.encoder1 = Stack([EncoderLayer(d_model, nhead, dim_feedforward, inner, dropout)], encoder_norm)
        self.encoder2 = Stack([EncoderLayer(d_model, nhead, dim_feedforward, inner, dropout)], encoder_norm)
        self.decoder = Stack([DecoderLayer(d_model, nhead, dim_feedforward, inner, dropout)], nn.LayerNorm(d_model))
        # the official `_reset_parameters` runs before `preset` exists: xavier on the layers only
        for p in self.parameters():
            if p.dim() > 1:
                nn.init.xavier_uniform_(p)
        self.preset = CorrectionNet(d_model, d_model)

    def forward(self, t3: torch.Tensor, t4: torch.Tensor, t5: torch.Tensor, pos: torch.Tensor,
                rows: int, cols: int, mask: torch.Tensor) -> torch.Tensor:
        memory = self.encoder1(t4, t3, pos, rows, cols, mask)
        memory = self.encoder2(t5, memory, pos, rows, cols, mask)
        tgt = t5 + _as_seq(self.preset(_as_map(t5, rows, cols)))
        return self.decoder(tgt, memory, pos, rows, cols)


def local_window_mask(rows: int, cols: int, window: int = 5) -> torch.Tensor:
    """``(rows cols)²`` float mask: 0 where key cell lies in the ``window``² square around the query
    cell (the official ``ATTE.MASK_SIZE`` loop), 1 elsewhere."""
    r, c = torch.meshgrid(torch.arange(rows), torch.arange(cols), indexing="ij")
    r, c = r.reshape(-1), c.reshape(-1)
    lo, hi = window // 2, window - 1 - window // 2
    dr = r[None, :] - r[:, None]
    dc = c[None, :] - c[:, None]
    inside = (dr >= -lo) & (dr <= hi) & (dc >= -lo) & (dc <= hi)
    return (~inside).float()


class LPATHead(nn.Module):
    """The official ``LOGO`` module (``grader``) on backbone layers of ``in_channels`` (3, 4, 5).

    ``channel`` (official 192; GroupNorm takes 32 groups, attention 8 heads: a multiple of 32) and
    ``inner`` (the correction path's width, official 512) size it; initialised as the official
    code does (``conv1`` weights N(0, 0.01), embeddings U(0, 1), the transformer layers xavier).
    """

    def __init__(self, channel: int = 192, mask_size: int = 5, in_channels: tuple[int, int, int] = (384, 384, 256),
                 inner: int = 512, dropout: float = 0.1) -> None:
        super().__init__()
        self.conv1 = conv_bn_relu(in_channels[0], channel, stride=2, bias=False)
        self.conv3 = conv_bn_relu(in_channels[1], channel, stride=2, bias=False)
        self.conv2 = conv_bn_relu(in_channels[2], channel, stride=2, bias=False)
        nn.init.normal_(self.conv1[0].weight, std=0.01)
        self.convloc = nn.Sequential(*[m for _ in range(3) for m in conv_bn_relu(channel, channel, norm="gn")],
                                     nn.Conv2d(channel, 4, 3, padding=1))
        self.convcls = nn.Sequential(*[m for _ in range(3) for m in conv_bn_relu(channel, channel, norm="gn")])
        self.row_embed = nn.Embedding(50, channel // 2)
        self.col_embed = nn.Embedding(50, channel // 2)
        nn.init.uniform_(self.row_embed.weight)
        nn.init.uniform_(self.col_embed.weight)
        self.transformer = LocalFormer(channel, 8, channel * 4, inner, dropout)
        self.cls1 = nn.Conv2d(channel, 2, 3, padding=1)
        self.cls2 = nn.Conv2d(channel, 1, 3, padding=1)
        self.mask_size = mask_size
        self._masks: dict[tuple[int, int, torch.device], torch.Tensor] = {}

    def _mask(self, rows: int, cols: int, device: torch.device) -> torch.Tensor:
        key = (rows, cols, device)
        if key not in self._masks:
            self._masks[key] = local_window_mask(rows, cols, self.mask_size).to(device)
        return self._masks[key]

    def forward(self, x: list[torch.Tensor], z: list[torch.Tensor]) -> tuple[torch.Tensor, ...]:
        res1 = self.conv1(xcorr_depthwise(x[0], z[0]))
        res2 = self.conv3(xcorr_depthwise(x[1], z[1]))
        res3 = self.conv2(xcorr_depthwise(x[2], z[2]))
        b, c, rows, cols = res3.shape
        device = res3.device
        col = self.col_embed(torch.arange(cols, device=device))
        row = self.row_embed(torch.arange(rows, device=device))
        pos = torch.cat([col.unsqueeze(0).repeat(rows, 1, 1), row.unsqueeze(1).repeat(1, cols, 1)], dim=-1)
        pos = pos.permute(2, 0, 1).unsqueeze(0).repeat(b, 1, 1, 1)
        out = self.transformer(_as_seq(res1), _as_seq(res2), _as_seq(res3), _as_seq(pos), rows, cols,
                               self._mask(rows, cols, device))
        res = _as_map(out, rows, cols)
        acls = self.convcls(res)
        return self.convloc(res), self.cls1(acls), self.cls2(acls)


class LPATNet(nn.Module):
    """The LPAT network (official ``ModelBuilder``): ``template(z)``, then ``track(x)``; ``forward(z, x)``
    for training. The defaults are the official sizes; ``backbone_width``, ``head_channels`` and
    ``embed_channels`` shrink it (``budget=cpu``)."""

    def __init__(self, backbone_width: float = 1.0, head_channels: int = 192, embed_channels: int = 512,
                 dropout: float = 0.1) -> None:
        super().__init__()
        if head_channels % 32:
            raise ValueError(f"LPAT head_channels must be a multiple of 32 (GroupNorm groups, 8 heads), got {head_channels}")
        self.backbone = AlexNet(returns=(3, 4, 5), width=backbone_width)
        self.grader = LPATHead(head_channels, in_channels=self.backbone.channels[3:], inner=embed_channels,
                               dropout=dropout)
        self.zf: list[torch.Tensor] = []

    def template(self, z: torch.Tensor) -> None:
        self.zf = self.backbone(z)

    def track(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        return self._named(self.grader(self.backbone(x), self.zf))

    def forward(self, z: torch.Tensor, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """Head outputs for template batch ``z`` and search batch ``x`` (the official training forward)."""
        return self._named(self.grader(self.backbone(x), self.backbone(z)))

    @staticmethod
    def _named(outputs: tuple[torch.Tensor, ...]) -> dict[str, torch.Tensor]:
        loc, cls1, cls2 = outputs
        return {"cls2": cls1, "cls3": cls2, "loc": loc}


@register("lpat")
class LPAT(DistanceGridTracker):
    """LPAT with the official ``LPATTracker`` post-processing."""

    checkpoint = Checkpoint(
        file="general_model.pth",
        published="github.com/vision4robotics/LPAT README (Baidu Netdisk, code o91m, and Google Drive)",
    )
    official: ClassVar[dict[str, float]] = {
        "exemplar_size": 127, "instance_size": 287, "context_amount": 0.5, "stride": 16, "score_size": 11,
        "search_size": 287, "penalty_k": 0.385, "window_influence": 0.205, "lr": 0.285, "w2": 1.0, "w3": 1.0,
    }
    score_keys = ("cls2", "cls3")
    architecture: ClassVar[dict[str, float]] = {"backbone_width": 1.0, "head_channels": 192, "embed_channels": 512}

    def build_network(self) -> nn.Module:  # type: ignore[override]
        arch = self.architecture
        return LPATNet(float(arch["backbone_width"]), int(arch["head_channels"]), int(arch["embed_channels"]))


replay_pysot(LPAT)
