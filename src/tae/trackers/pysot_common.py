"""What the pysot-style vision4robotics trackers (SiamAPN++, PRL-Track, LPAT) share.

Re-typed from the official code (vision4robotics/SiamAPN ``SiamAPN++/pysot``, PRL-Track and
LPAT ``pysot``; ``reference/trackers_ope.md`` §A.0):

* ``AlexNet``: the AlexNet-BN backbone (``backbone.layer1..5``), returning the layers each
  method's head reads;
* ``get_subwindow``: the context crop, padded with the frame's per-channel mean (cast to uint8
  as the official ``te_im`` is), resized with ``cv2.resize`` to the network's size;
* ``PysotTracker``: the shared ``init``/``track``: ``s_z = sqrt((w + p)(h + p))`` with
  ``p = 0.5 (w + h)``, the scale/aspect penalty ``exp(-(r_c s_c - 1) k)`` with its ``+1e-5``
  terms, the additive ``np.hanning`` window, ``np.argmax`` (a NaN wins, as in the official
  code), size smoothing with ``lr = penalty * score * LR``, and ``_bbox_clip`` with Python
  ``min``/``max`` (so a NaN size becomes 10). Subclasses supply the network and ``decode``
  (score fusion and box decoding of their heads).

Conventions at our interface: RGB frames and ``[x, y, w, h]`` boxes with centre ``x + w/2``; the
network gets BGR 0–255 crops like the official ``cv2.imread`` frames. The official test scripts
call ``init(img, [x + 0.5, y + 0.5, w, h])`` and take the centre ``x' + (w - 1)/2``: the same
centre, so our ``init`` takes the benchmark's box unchanged.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import cv2
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from tae.trackers.deep import DeepTracker
from tae.trackers.parity import load_scripted_network, read_box_lines, read_fixture_frames, register_replay


class AlexNet(nn.Module):
    """AlexNet with BatchNorm (the pysot ``alexnet-bn`` backbone); returns layers ``returns`` (1-based).

    ``width`` scales every layer's channels (the official ``width_mult``: ``int(c * width)``).
    """

    full_channels = (3, 96, 256, 384, 384, 256)

    def __init__(self, returns: tuple[int, ...] = (4, 5), width: float = 1.0) -> None:
        super().__init__()
        self.channels = c = (3, *(int(n * width) for n in self.full_channels[1:]))
        self.layer1 = nn.Sequential(nn.Conv2d(c[0], c[1], 11, stride=2), nn.BatchNorm2d(c[1]),
                                    nn.MaxPool2d(3, stride=2), nn.ReLU(inplace=True))
        self.layer2 = nn.Sequential(nn.Conv2d(c[1], c[2], 5), nn.BatchNorm2d(c[2]),
                                    nn.MaxPool2d(3, stride=2), nn.ReLU(inplace=True))
        self.layer3 = nn.Sequential(nn.Conv2d(c[2], c[3], 3), nn.BatchNorm2d(c[3]), nn.ReLU(inplace=True))
        self.layer4 = nn.Sequential(nn.Conv2d(c[3], c[4], 3), nn.BatchNorm2d(c[4]), nn.ReLU(inplace=True))
        self.layer5 = nn.Sequential(nn.Conv2d(c[4], c[5], 3), nn.BatchNorm2d(c[5]))
        self.returns = tuple(returns)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        out = []
        for i, layer in enumerate((self.layer1, self.layer2, self.layer3, self.layer4, self.layer5), start=1):
            x = layer(x)
            if i in self.returns:
                out.append(x)
        return out


def xcorr_depthwise(x: torch.Tensor, kernel: torch.Tensor) -> torch.Tensor:
    """Depth-wise cross-correlation of search features ``x`` with template features ``kernel``."""
    batch, channel = kernel.shape[:2]
    out = F.conv2d(x.reshape(1, batch * channel, *x.shape[2:]),
                   kernel.reshape(batch * channel, 1, *kernel.shape[2:]), groups=batch * channel)
    return out.reshape(batch, channel, *out.shape[2:])


def conv_bn_relu(cin: int, cout: int, stride: int = 1, bias: bool = True, norm: str = "bn", groups: int = 32) -> nn.Sequential:
    """3x3 conv (padding 1) + BatchNorm or GroupNorm + ReLU, the heads' building block."""
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=bias),
                         nn.BatchNorm2d(cout) if norm == "bn" else nn.GroupNorm(groups, cout), nn.ReLU(inplace=True))


def get_subwindow(im: np.ndarray, pos: np.ndarray, model_sz: int, original_sz: int,
                  avg_chans: np.ndarray) -> tuple[np.ndarray, float, float]:
    """The square crop of side ``original_sz`` centred at ``pos``, resized to ``model_sz``.

    Returns the uint8 ``(model_sz, model_sz, 3)`` patch (channel order of ``im``) and the crop's
    top-left corner in frame pixels (for mapping boxes into the crop).
    """
    sz = original_sz
    c = (original_sz + 1) / 2
    xmin = np.floor(pos[0] - c + 0.5)
    ymin = np.floor(pos[1] - c + 0.5)
    xmax, ymax = xmin + sz - 1, ymin + sz - 1
    rows, cols, k = im.shape
    left, top = int(max(0.0, -xmin)), int(max(0.0, -ymin))
    right, bottom = int(max(0.0, xmax - cols + 1)), int(max(0.0, ymax - rows + 1))
    x0, x1, y0, y1 = int(xmin + left), int(xmax + left + 1), int(ymin + top), int(ymax + top + 1)
    if any((top, bottom, left, right)):
        padded = np.zeros((rows + top + bottom, cols + left + right, k), np.uint8)
        padded[top:top + rows, left:left + cols, :] = im
        if top:
            padded[0:top, left:left + cols, :] = avg_chans
        if bottom:
            padded[rows + top:, left:left + cols, :] = avg_chans
        if left:
            padded[:, 0:left, :] = avg_chans
        if right:
            padded[:, cols + left:, :] = avg_chans
        patch = padded[y0:y1, x0:x1, :]
    else:
        patch = im[y0:y1, x0:x1, :]
    if model_sz != original_sz:
        patch = cv2.resize(np.ascontiguousarray(patch), (model_sz, model_sz))
    return patch, float(xmin), float(ymin)


def cosine_window(size: int) -> np.ndarray:
    """The flattened ``np.outer(np.hanning(size), np.hanning(size))`` (symmetric Hann) window."""
    hanning = np.hanning(size)
    return np.outer(hanning, hanning).flatten()


def foreground_score(cls: torch.Tensor) -> np.ndarray:
    """Softmax foreground probability per cell of a ``[1, 2, H, W]`` logit map (``_convert_score``)."""
    score = cls.permute(1, 2, 3, 0).contiguous().view(2, -1).permute(1, 0)
    return F.softmax(score, dim=1)[:, 1].cpu().numpy()


def raw_score(cls: torch.Tensor) -> np.ndarray:
    """A 1-channel score map flattened as the official ``view(-1)``."""
    return cls.reshape(-1).cpu().numpy()


def _change(r: np.ndarray) -> np.ndarray:
    return np.maximum(r, 1.0 / (r + 1e-5))


def _sz(w: Any, h: Any) -> Any:
    pad = (w + h) * 0.5
    return np.sqrt((w + pad) * (h + pad))


class PysotTracker(DeepTracker):
    """The shared pysot-style init/track; subclasses give ``official`` options, the network,
    ``score_size`` and ``decode``."""

    network_order = "bgr"
    official: ClassVar[dict[str, float]]
    """The official hyper-parameters (``conf/tracker/<name>.yaml`` names them the same way)."""
    freeze_large_target: ClassVar[bool] = False
    """PRL/LPAT: keep the first ``s_z`` while the target covers over half the frame."""

    def __init__(self, weights: str | Path | None = None, device: str = "cpu", network: Any = None,
                 options_from_checkpoint: bool = False, **options: float) -> None:
        architecture = {k: options.pop(k) for k in list(options) if k in self.architecture}
        unknown = sorted(set(options) - set(self.official))
        if unknown:
            raise TypeError(f"tracker {self.name!r}: unknown option(s) {', '.join(unknown)}; "
                            f"it takes {', '.join(sorted({*self.official, *self.architecture}))}")
        super().__init__(weights, device, network, options_from_checkpoint, **architecture)
        self.options = {**self.official, **{k: float(v) for k, v in options.items()}}
        self.exemplar_size = int(self.options["exemplar_size"])
        self.instance_size = int(self.options["instance_size"])
        self.window = cosine_window(self.score_size())
        self.best_score = float("nan")

    def score_size(self) -> int:
        """Side of the score map."""
        raise NotImplementedError

    def decode(self, outputs: dict[str, torch.Tensor]) -> tuple[np.ndarray, np.ndarray]:
        """``(score (n,), boxes (4, n) as cx, cy, w, h in search-crop pixels relative to its centre)``."""
        raise NotImplementedError

    def _context_side(self) -> Any:
        w, h = self.size
        context = self.options["context_amount"] * np.sum(self.size)
        return np.sqrt((w + context) * (h + context))

    def _box_in_crop(self, xmin: float, ymin: float, scale: float) -> np.ndarray:
        cx, cy = self.center_pos
        w, h = self.size
        return np.array([(cx - w / 2 - xmin) * scale, (cy - h / 2 - ymin) * scale, w * scale, h * scale])

    def _crop(self, frame_rgb: np.ndarray, model_sz: int, original_sz: int) -> torch.Tensor:
        patch, xmin, ymin = get_subwindow(frame_rgb, self.center_pos, model_sz, original_sz, self.channel_average)
        return self.network_crop(patch[:, :, ::-1], self._box_in_crop(xmin, ymin, model_sz / original_sz))

    @torch.inference_mode()
    def _init(self, frame_rgb: np.ndarray, box: np.ndarray) -> None:
        self.center_pos = np.array([box[0] + box[2] / 2, box[1] + box[3] / 2])
        self.size = np.array([box[2], box[3]])
        self.first_side = round(self._context_side())
        self.channel_average = np.mean(frame_rgb, axis=(0, 1))
        self.best_score = float("nan")
        self.net.template(self._crop(frame_rgb, self.exemplar_size, self.first_side))

    @torch.inference_mode()
    # sqrt of negative predicted sizes (NaN) and zero predicted heights (inf), as in the official code
    @np.errstate(invalid="ignore", divide="ignore")
    def _update(self, frame_rgb: np.ndarray) -> tuple[np.ndarray, bool]:
        opt = self.options
        s_z = self._context_side()
        if self.freeze_large_target and self.size[0] * self.size[1] > 0.5 * frame_rgb.shape[0] * frame_rgb.shape[1]:
            s_z = self.first_side
        scale_z = self.exemplar_size / s_z
        s_x = s_z * (self.instance_size / self.exemplar_size)
        outputs = self.net.track(self._crop(frame_rgb, self.instance_size, round(s_x)))
        score, pred_bbox = self.decode(outputs)

        s_c = _change(_sz(pred_bbox[2, :], pred_bbox[3, :]) / _sz(self.size[0] * scale_z, self.size[1] * scale_z))
        r_c = _change((self.size[0] / (self.size[1] + 1e-5)) / (pred_bbox[2, :] / (pred_bbox[3, :] + 1e-5)))
        penalty = np.exp(-(r_c * s_c - 1) * opt["penalty_k"])
        pscore = penalty * score
        pscore = pscore * (1 - opt["window_influence"]) + self.window * opt["window_influence"]
        best_idx = np.argmax(pscore)
        bbox = pred_bbox[:, best_idx] / scale_z
        lr = penalty[best_idx] * score[best_idx] * opt["lr"]
        cx = bbox[0] + self.center_pos[0]
        cy = bbox[1] + self.center_pos[1]
        width = self.size[0] * (1 - lr) + bbox[2] * lr
        height = self.size[1] * (1 - lr) + bbox[3] * lr
        rows, cols = frame_rgb.shape[:2]
        # Python min/max, as the official _bbox_clip: min(nan, W) is nan and max(10, nan) is 10
        cx, cy = max(0, min(cx, cols)), max(0, min(cy, rows))
        width, height = max(10, min(width, cols)), max(10, min(height, rows))
        self.center_pos = np.array([cx, cy])
        self.size = np.array([width, height])
        self.best_score = float(score[best_idx])
        return np.array([cx - width / 2, cy - height / 2, width, height], dtype=np.float64), True


class DistanceGridTracker(PysotTracker):
    """PRL-Track and LPAT: an anchor-free ``score_size`` grid with a softmax and a raw score branch
    (the network's output keys ``score_keys``) fused as ``(w2 * softmax + w3 * raw) / 2``, and
    l/t/r/b distances per cell."""

    freeze_large_target = True
    score_keys: ClassVar[tuple[str, str]]
    """The network's output keys of the softmax and the raw score branch."""

    def score_size(self) -> int:
        return int(self.options["score_size"])

    def decode(self, outputs: dict[str, torch.Tensor]) -> tuple[np.ndarray, np.ndarray]:
        opt, (softmax_key, raw_key) = self.options, self.score_keys
        score = (foreground_score(outputs[softmax_key]) * opt["w2"] + raw_score(outputs[raw_key]) * opt["w3"]) / 2
        return score, decode_distances(outputs["loc"], self.score_size(), int(opt["stride"]), int(opt["search_size"]))


def pysot_anchor_grid(size: int, stride: int, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres ``(x, y)`` of a ``size``² map, flattened row-major, relative to the crop centre."""
    line = stride * np.linspace(0, size - 1, size) + offset
    return np.tile(line, size).reshape(-1), np.tile(line.reshape(-1, 1), size).reshape(-1)


def distances_to_boxes(shap: np.ndarray, size: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``(n, 4)`` cx, cy, w, h from per-cell (left, right, top, bottom) distances ``shap[4, H, W]``."""
    xx = np.int16(np.tile(np.linspace(0, size - 1, size), size).reshape(-1))
    yy = np.int16(np.tile(np.linspace(0, size - 1, size).reshape(-1, 1), size).reshape(-1))
    w = shap[0, yy, xx] + shap[1, yy, xx]
    h = shap[2, yy, xx] + shap[3, yy, xx]
    boxes = np.zeros((size ** 2, 4))
    boxes[:, 0] = x - shap[0, yy, xx] + w / 2
    boxes[:, 1] = y - shap[2, yy, xx] + h / 2
    boxes[:, 2] = w
    boxes[:, 3] = h
    return boxes


def decode_distances(loc: torch.Tensor, size: int, stride: int, search_size: int = 287) -> np.ndarray:
    """PRL/LPAT ``generate_anchor``: ``(4, n)`` boxes from the ``tanh``-coded distance map ``loc``.

    ``dcon`` clips to ±0.99 (else ``atanh`` gives NaN/inf) and inverts the ``tanh``; the scale 143
    and first-cell offset 63 are constants of the official code, and the grid is centred with
    ``TRAIN.SEARCH_SIZE // 2`` (``search_size``), not the tracking ``INSTANCE_SIZE``.
    """
    x = loc[0].cpu().numpy().copy()
    x[x <= -1] = -0.99
    x[x >= 1] = 0.99
    shap = (np.log(1 + x) - np.log(1 - x)) / 2 * 143
    cx, cy = pysot_anchor_grid(size, stride, 63 - search_size // 2)
    return distances_to_boxes(shap, size, cx, cy).transpose()


@torch.inference_mode()
def network_outputs(net: Any, template: np.ndarray, search: np.ndarray) -> dict[str, np.ndarray]:
    """The network's raw outputs for a fixture's ``net_inputs`` (``template(z)``, then ``track(x)``),
    as the official ``ModelBuilder`` is called by the tracker."""
    net.template(torch.from_numpy(np.ascontiguousarray(template)))
    return {k: v.cpu().numpy() for k, v in net.track(torch.from_numpy(np.ascontiguousarray(search))).items()}


def replay_pysot(tracker_cls: type[PysotTracker]) -> Any:
    """The ``postproc_*`` replay of a pysot-style port (boxes as the official test script writes them)."""

    def replay(fixture_dir: Path, frames_dir: Path, suffix: str = "") -> dict[str, Any]:
        tracker = tracker_cls(network=load_scripted_network(fixture_dir, suffix))
        lines = read_box_lines(fixture_dir / f"postproc_boxes{suffix}.txt")
        frames = read_fixture_frames(frames_dir)[: len(lines)]
        # line 1 is the box the test script passes, [x + 0.5, y + 0.5, w, h]
        tracker.init(frames[0], lines[0] - np.array([0.5, 0.5, 0.0, 0.0]))
        boxes, scores = [lines[0]], [float("nan")]
        for frame in frames[1:]:
            boxes.append(tracker.update(frame))
            scores.append(tracker.best_score)
        return {"boxes": np.asarray(boxes, dtype=np.float64), "scores": np.asarray(scores, dtype=np.float64)}

    return register_replay(tracker_cls.name)(replay)
