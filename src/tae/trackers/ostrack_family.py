"""What the one-stream ViT trackers share (OSTrack, AVTrack): blocks, crops, centre head, tracking loop.

botaoye/OSTrack and wuyou3474/AVTrack (an OSTrack fork) have the same test-time pipeline
(``lib/test/tracker/ostrack.py``, ``avtrack.py``):

* ``sample_target``: a square crop of side ``ceil(sqrt(w h) * factor)`` centred on the box, its
  corner ``round(centre - side / 2)`` (Python's round, half to even), zero padding outside the
  frame, ``cv2.resize`` (bilinear) to the network size. The official bottom/right padding is
  ``max(x2 - W + 1, 0)``: one column/row more than needed, so the frame's last column and row
  are replaced by zeros whenever the crop reaches them. Kept, since the released weights were
  trained and evaluated with it.
* ``Preprocessor``: RGB ``x / 255``, ImageNet mean/std, float32. The crop hook acts just before.
* ``track``: response = centre score map × ``hann2d(feat_sz, centered=True)`` (multiplied);
  ``CenterPredictor.cal_bbox`` (argmax, its size and offset); ``× search_size / resize_factor``;
  ``map_box_back`` around the previous centre (not the rounded crop corner); ``clip_box(margin=10)``.
  The arithmetic keeps the official dtypes: torch float32 up to ``tolist()``, Python floats after.

The network pieces (patch embedding, pre-norm blocks, centre head) carry the official module
names, so the authors' checkpoints load strictly. They are written here, not taken from timm:
the official code pins timm 0.5.4 (OSTrack) and 0.9.10 (AVTrack), which cannot share one
environment, and the blocks are a few lines each.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from pathlib import Path
from typing import Any, ClassVar

import cv2
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from tae.boxes import CropWindow
from tae.trackers.deep import DeepTracker
from tae.trackers.parity import load_scripted_network, read_box_lines, read_fixture_frames

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
LAYER_NORM_EPS = 1e-6
PATCH = 16
PRETRAIN_IMG_SIZE = 224
"""The ImageNet size the backbones were built at: it fixes the (unused) ``pos_embed`` shape."""


# ----------------------------------------------------------------------------------------------
# network blocks


class PatchEmbed(nn.Module):
    """Non-overlapping ``patch``×``patch`` convolution, tokens ``(B, N, C)``."""

    def __init__(self, patch: int, dim: int) -> None:
        super().__init__()
        self.proj = nn.Conv2d(3, dim, kernel_size=patch, stride=patch)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(x).flatten(2).transpose(1, 2)


class Mlp(nn.Module):
    """``fc1`` → exact GELU → ``fc2`` (timm's ``Mlp`` as both trackers instantiate it)."""

    def __init__(self, dim: int, hidden: int) -> None:
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.act = nn.GELU()
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(self.act(self.fc1(x)))


class Attention(nn.Module):
    """Multi-head self-attention with a fused ``qkv`` projection (OSTrack's order of operations).

    ``forward`` returns the output and the attention weights ``(B, heads, N, N)`` (candidate
    elimination reads them). Subclasses change only ``weights``.
    """

    def __init__(self, dim: int, num_heads: int) -> None:
        super().__init__()
        self.num_heads = num_heads
        self.scale = (dim // num_heads) ** -0.5
        self.qkv = nn.Linear(dim, dim * 3)
        self.proj = nn.Linear(dim, dim)

    def weights(self, q: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
        return ((q @ k.transpose(-2, -1)) * self.scale).softmax(dim=-1)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        b, n, c = x.shape
        q, k, v = self.qkv(x).reshape(b, n, 3, self.num_heads, c // self.num_heads).permute(2, 0, 3, 1, 4).unbind(0)
        attn = self.weights(q, k)
        out = (attn @ v).transpose(1, 2).reshape(b, n, c)
        return self.proj(out), attn


class ScaledQueryAttention(Attention):
    """timm ≥ 0.9's non-fused branch (AVTrack, ORTrack): ``q`` is scaled before the product."""

    def weights(self, q: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
        return ((q * self.scale) @ k.transpose(-2, -1)).softmax(dim=-1)


class FusedAttention(Attention):
    """timm ≥ 0.9's fused branch: ``scaled_dot_product_attention`` (no attention weights returned)."""

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        b, n, c = x.shape
        q, k, v = self.qkv(x).reshape(b, n, 3, self.num_heads, c // self.num_heads).permute(2, 0, 3, 1, 4).unbind(0)
        out = F.scaled_dot_product_attention(q, k, v).transpose(1, 2).reshape(b, n, c)
        return self.proj(out), None


class Block(nn.Module):
    """Pre-norm transformer block: ``x + attn(norm1(x))``, then ``x + mlp(norm2(x))``."""

    def __init__(self, dim: int, num_heads: int, attention: type[Attention] = Attention, mlp_ratio: float = 4.0) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, eps=LAYER_NORM_EPS)
        self.attn = attention(dim, num_heads)
        self.norm2 = nn.LayerNorm(dim, eps=LAYER_NORM_EPS)
        self.mlp = Mlp(dim, int(dim * mlp_ratio))

    def attend(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The attention half: ``(x + attn(norm1(x)), attention weights)``."""
        out, attn = self.attn(self.norm1(x))
        return x + out, attn

    def feed_forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.mlp(self.norm2(x))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.feed_forward(self.attend(x)[0])


class OneStreamViT(nn.Module):
    """Shared parameters of the one-stream backbones: patch embedding, position embeddings, norm.

    ``pos_embed`` and ``cls_token`` (the ImageNet model's) are in the released checkpoints but
    unused at test time: template and search tokens get ``pos_embed_z`` / ``pos_embed_x``.
    """

    def __init__(self, dim: int, depth: int, num_heads: int, template_size: int, search_size: int,
                 block: type[nn.Module], patch: int = PATCH, **block_options: Any) -> None:
        super().__init__()
        self.patch_embed = PatchEmbed(patch, dim)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, dim))
        self.pos_embed = nn.Parameter(torch.zeros(1, (PRETRAIN_IMG_SIZE // patch) ** 2 + 1, dim))
        self.pos_embed_z = nn.Parameter(torch.zeros(1, (template_size // patch) ** 2, dim))
        self.pos_embed_x = nn.Parameter(torch.zeros(1, (search_size // patch) ** 2, dim))
        self.blocks = nn.Sequential(*[block(dim, num_heads, **block_options) for _ in range(depth)])
        self.norm = nn.LayerNorm(dim, eps=LAYER_NORM_EPS)

    def embed(self, z: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        """Template and search tokens with their position embeddings, concatenated (template first)."""
        return torch.cat([self.patch_embed(z) + self.pos_embed_z, self.patch_embed(x) + self.pos_embed_x], dim=1)


def conv_bn_relu(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, kernel_size=3, padding=1), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class CenterHead(nn.Module):
    """OSTrack's ``CenterPredictor``: centre score, size and offset maps on the search feature grid."""

    def __init__(self, inplanes: int, feat_sz: int, channel: int = 256) -> None:
        super().__init__()
        self.feat_sz = feat_sz
        widths = (inplanes, channel, channel // 2, channel // 4, channel // 8)
        for branch, out in (("ctr", 1), ("offset", 2), ("size", 2)):
            for i in range(4):
                self.add_module(f"conv{i + 1}_{branch}", conv_bn_relu(widths[i], widths[i + 1]))
            self.add_module(f"conv5_{branch}", nn.Conv2d(widths[4], out, kernel_size=1))

    def _branch(self, name: str, x: torch.Tensor) -> torch.Tensor:
        for i in range(1, 6):
            x = getattr(self, f"conv{i}_{name}")(x)
        return x

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        def squash(t: torch.Tensor) -> torch.Tensor:
            return t.sigmoid().clamp(min=1e-4, max=1 - 1e-4)

        return {
            "score_map": squash(self._branch("ctr", x)),
            "size_map": squash(self._branch("size", x)),
            "offset_map": self._branch("offset", x),
        }

    def decode(self, tokens: torch.Tensor) -> dict[str, torch.Tensor]:
        """Head outputs from backbone tokens ``(B, Lz + Lx, C)``: the last ``feat_sz²`` are the search grid."""
        search = tokens[:, -self.feat_sz ** 2:]
        b, _, c = search.shape
        fmap = search.transpose(1, 2).reshape(b, c, self.feat_sz, self.feat_sz).contiguous()
        out = self(fmap)
        out["pred_boxes"] = cal_bbox(out["score_map"], out["size_map"], out["offset_map"], self.feat_sz).view(b, 1, 4)
        return out


def cal_bbox(score_map: torch.Tensor, size_map: torch.Tensor, offset_map: torch.Tensor, feat_sz: int) -> torch.Tensor:
    """``CenterPredictor.cal_bbox``: ``(B, 4)`` normalised ``cx, cy, w, h`` at the argmax of ``score_map``."""
    _, idx = torch.max(score_map.flatten(1), dim=1, keepdim=True)
    idx_y = idx // feat_sz
    idx_x = idx % feat_sz
    gather = idx.unsqueeze(1).expand(idx.shape[0], 2, 1)
    size = size_map.flatten(2).gather(dim=2, index=gather)
    offset = offset_map.flatten(2).gather(dim=2, index=gather).squeeze(-1)
    return torch.cat([(idx_x.to(torch.float) + offset[:, :1]) / feat_sz,
                      (idx_y.to(torch.float) + offset[:, 1:]) / feat_sz,
                      size.squeeze(-1)], dim=1)


# ----------------------------------------------------------------------------------------------
# crops and box arithmetic (lib/train/data/processing_utils.py, lib/test/utils/hann.py, box_ops.py)


def sample_target(frame: np.ndarray, box: list[float], factor: float, output_sz: int) -> tuple[np.ndarray, float, tuple[int, int, int]]:
    """The official square crop around ``box`` resized to ``output_sz``.

    Returns ``(crop uint8 (output_sz, output_sz, 3), resize_factor, (x1, y1, crop_sz))``; the
    crop's top-left corner in the frame is ``(x1, y1)`` and it spans ``crop_sz`` frame pixels.
    """
    x, y, w, h = box
    crop_sz = math.ceil(math.sqrt(w * h) * factor)
    if crop_sz < 1:
        raise ValueError(f"box {box} is too small to crop (side {crop_sz} px)")
    x1 = round(x + 0.5 * w - crop_sz * 0.5)
    y1 = round(y + 0.5 * h - crop_sz * 0.5)
    x2, y2 = x1 + crop_sz, y1 + crop_sz
    x1_pad, y1_pad = max(0, -x1), max(0, -y1)
    x2_pad = max(x2 - frame.shape[1] + 1, 0)
    y2_pad = max(y2 - frame.shape[0] + 1, 0)
    inside = frame[y1 + y1_pad:y2 - y2_pad, x1 + x1_pad:x2 - x2_pad, :]
    if inside.size == 0:
        # the crop misses the frame (a box off its edge): all padding, where the official code's
        # copyMakeBorder raises on the empty slice
        padded = np.zeros((crop_sz, crop_sz, frame.shape[2]), frame.dtype)
    else:
        padded = cv2.copyMakeBorder(inside, y1_pad, y2_pad, x1_pad, x2_pad, cv2.BORDER_CONSTANT)
    crop = cv2.resize(padded, (output_sz, output_sz))
    return crop, output_sz / crop_sz, (x1, y1, crop_sz)


def crop_window(origin: tuple[int, int, int], resize_factor: float) -> CropWindow:
    """The frame → crop mapping of the crop ``sample_target`` made at ``origin``."""
    return CropWindow(float(origin[0]), float(origin[1]), float(resize_factor))


def hann1d(size: int) -> torch.Tensor:
    """The centred cosine window of ``hann2d(centered=True)``: zero just outside both ends."""
    return 0.5 * (1 - torch.cos((2 * math.pi / (size + 1)) * torch.arange(1, size + 1).float()))


def hann2d(size: int) -> torch.Tensor:
    """``(1, 1, size, size)`` outer product of ``hann1d`` (float32)."""
    window = hann1d(size)
    return window.reshape(1, 1, -1, 1) * window.reshape(1, 1, 1, -1)


def clip_box(box: list[float], height: int, width: int, margin: int = 0) -> list[float]:
    """Official ``clip_box``: corners into the frame with ``margin`` kept inside; w, h ≥ ``margin``."""
    x1, y1, w, h = box
    x2, y2 = x1 + w, y1 + h
    x1 = min(max(0, x1), width - margin)
    x2 = min(max(margin, x2), width)
    y1 = min(max(0, y1), height - margin)
    y2 = min(max(margin, y2), height)
    return [x1, y1, max(margin, x2 - x1), max(margin, y2 - y1)]


def map_box_back(state: list[float], pred_box: list[float], search_size: int, resize_factor: float) -> list[float]:
    """Crop-relative ``cx, cy, w, h`` (frame pixels) → frame ``[x, y, w, h]``, around the previous centre."""
    cx_prev, cy_prev = state[0] + 0.5 * state[2], state[1] + 0.5 * state[3]
    cx, cy, w, h = pred_box
    half_side = 0.5 * search_size / resize_factor
    cx_real = cx + (cx_prev - half_side)
    cy_real = cy + (cy_prev - half_side)
    return [cx_real - 0.5 * w, cy_real - 0.5 * h, w, h]


# ----------------------------------------------------------------------------------------------
# the tracker


class OneStreamTracker(DeepTracker):
    """The OSTrack-style ``initialize`` / ``track`` loop around the network ``self.net``.

    Subclasses build the network (``build_network``) and say how it is called
    (``network_outputs``); everything else is here. Frames arrive RGB, as the official runner
    feeds them. The crop hook (``enhance_at=crops``) sees each crop after cropping and resizing,
    before normalisation: float ``(1, 3, H, W)`` RGB 0–255, with the target's box in the crop
    (the init box for the template, the previous box for the search crop).
    """

    network_order = "rgb"
    clip_margin: ClassVar[int] = 10

    def __init__(self, weights: str | Path | None = None, device: str = "cpu", network: Any = None, *,
                 template_size: int = 128, search_size: int = 256, search_factor: float = 4.0,
                 template_factor: float = 2.0) -> None:
        if not (search_factor > 0 and template_factor > 0):
            raise ValueError(f"{self.name}: search_factor and template_factor must be > 0, got "
                             f"{search_factor!r} and {template_factor!r}")
        self.template_size = int(template_size)
        self.search_size = int(search_size)
        self.search_factor = float(search_factor)
        self.template_factor = float(template_factor)
        super().__init__(weights, device, network)
        self.feat_sz = self.search_size // PATCH
        self.output_window = hann2d(self.feat_sz).to(self.device)
        self.mean = torch.tensor(IMAGENET_MEAN, device=self.device).view(1, 3, 1, 1)
        self.std = torch.tensor(IMAGENET_STD, device=self.device).view(1, 3, 1, 1)
        self.state: list[float] = []
        self.template: torch.Tensor | None = None

    @abstractmethod
    def network_outputs(self, template: torch.Tensor, search: torch.Tensor) -> dict[str, torch.Tensor]:
        """The official forward call; returns at least ``score_map``, ``size_map``, ``offset_map``."""

    def crop_input(self, frame: np.ndarray, box: list[float], factor: float, size: int) -> tuple[torch.Tensor, float]:
        """The normalised network input cropped around ``box`` (through the crop hook), its resize factor."""
        crop, resize_factor, origin = sample_target(frame, box, factor, size)
        window = crop_window(origin, resize_factor)
        pixels = self.network_crop(crop, window.to_crop(box), window)
        return ((pixels / 255.0) - self.mean) / self.std, resize_factor

    def _init(self, frame_rgb: np.ndarray, box: np.ndarray) -> None:
        self.state = [float(v) for v in box]
        self.template, _ = self.crop_input(frame_rgb, self.state, self.template_factor, self.template_size)

    def _update(self, frame_rgb: np.ndarray) -> tuple[np.ndarray, bool]:
        height, width = frame_rgb.shape[:2]
        search, resize_factor = self.crop_input(frame_rgb, self.state, self.search_factor, self.search_size)
        with torch.inference_mode():
            out = self.network_outputs(self.template, search)
            response = self.output_window * out["score_map"]
            pred_boxes = cal_bbox(response, out["size_map"], out["offset_map"], self.feat_sz).view(-1, 4)
            pred_box = (pred_boxes.mean(dim=0) * self.search_size / resize_factor).tolist()
        self.state = clip_box(map_box_back(self.state, pred_box, self.search_size, resize_factor),
                              height, width, margin=self.clip_margin)
        return np.array(self.state, dtype=np.float64), True


def replay_one_stream(tracker: type[OneStreamTracker], fixture_dir: Path, frames_dir: Path, suffix: str = "",
                      **options: Any) -> dict[str, Any]:
    """The post-processing fixture replay (``tae.trackers.parity``) for an OSTrack-style port.

    The scripted network stands in for ``forward``; ``cal_bbox`` and everything after it is the
    port's own, as in the official fixture run. Init gets the GT box unchanged (OSTrack convention).
    """
    net = load_scripted_network(fixture_dir, suffix)
    port = tracker(network=net, **options)
    frames = read_fixture_frames(frames_dir)
    init_box = read_box_lines(fixture_dir / f"postproc_boxes{suffix}.txt")[0]
    boxes = [port.init(frames[0], init_box)] + [port.update(frame) for frame in frames[1:]]
    return {"boxes": np.array(boxes, dtype=np.float64), "scores": None}
