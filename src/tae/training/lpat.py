"""LPAT's training targets and losses, ported from vision4robotics/LPAT.

``pysot/datasets/anchortarget.py`` (``AnchorTarget.get``) assigns, for a target box ``x1, y1, x2,
y2`` in the 287² search crop, on the 11x11 map whose cell ``(r, c)`` sits at ``(16 c + 63, 16 r +
63)``:

* ``label_cls2`` (cross-entropy branch): 1 in the inner half of the box's cell span, -2 (ignored) in
  a ring of a quarter span around it, -1 (ignored) elsewhere, and 0 (negative) at ``int(2.5 n_pos)``
  of the -1 cells drawn at random;
* ``labelcls3`` (BCE branch): ``1 - normalised squared distance`` (cells 4 units apart) from the
  span's centre inside the radius ``(w//2 + h//2) 4 / 1.2`` (in cells' units), 0 outside;
* ``weightxff`` (weights of the IoU loss): the same ramp inside the radius ``(w//2 + h//2) 4 / 1.5``,
  with a random quarter of the cells above 0.8 raised to 1.5;
* ``labelxff``: ``tanh(d / 143)`` of the cell's distances ``d`` to the box's left, right, top and
  bottom edges (computed in float32, as the official code does).

``pysot/models/model_builder.py`` (``forward``) and ``pysot/models/loss.py`` score the head's
``cls2`` (2 logits), ``cls3`` (1 logit) and ``loc`` (4 tanh-coded distances) against them:
``select_cross_entropy_loss`` (positives and negatives weigh 1/2 each), ``BCEWithLogitsLoss``,
and ``IOULoss`` (``-log IoU``, weighted by ``weightxff``) on boxes decoded from ``loc`` and from
``labelxff`` (``atanh`` after clamping to ±0.99: no gradient reaches a clamped cell); total =
``LOC_WEIGHT w3 loc + CLS_WEIGHT (w4 cls2 + w5 cls3)`` with the yaml's 2.0, 1.0, 1.0, 1.0, 1.0.

Quirks of the official code, reproduced with ``quirks=True`` (the default, what the released
weights were trained with): a cell whose squared distance equals the weight radius² exactly keeps
that squared distance as its weight (the code sets ``<`` and ``>`` but not ``==``); the ignore
ring's slice starts wrap around when negative (``index - h//4 < 0`` is a Python slice from the end,
which leaves the ring out); a batch with exactly one positive (or negative) cell gets no loss for it
(``nonzero().squeeze()`` becomes 0-d and ``get_cls_loss`` returns 0). ``quirks=False``: ties weigh
0, slices clip at 0, one cell counts. A box whose cell span gives a zero radius (``w//2 + h//2 ==
0``, a target under ~32 px in the search crop) makes the official code fail on an empty array;
here its ramp labels stay 0 (never the case for crops made at the official scale).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch
import torch.nn.functional as F

SIZE = 11  # TRAIN.OUTPUT_SIZE
STRIDE = 16  # ANCHOR.STRIDE
OFFSET = 63  # first cell centre in the 287 crop
SCALE = 143  # 287 // 2: distances are coded as tanh(d / 143)
RAMP_UNIT = 4  # `ran`: cells are 4 units apart in the ramps


def _select(cells: tuple[np.ndarray, ...], keep: int, rng: np.random.RandomState) -> tuple[np.ndarray, ...]:
    """``AnchorTarget.select``: ``keep`` of the ``cells`` at random (all when there are no more)."""
    num = len(cells[0])
    if num <= keep:
        return cells
    order = np.arange(num)
    rng.shuffle(order)
    return tuple(c[order[:keep]] for c in cells)


def _squared_distances(index: np.ndarray) -> np.ndarray:
    """Squared distance (in ramp units) of every cell to the centre of the box's cell span."""
    rows = np.arange(SIZE)[:, None]
    cols = np.arange(SIZE)[None, :]
    return (((rows - (index[1] + index[3]) / 2) * RAMP_UNIT) ** 2
            + ((cols - (index[0] + index[2]) / 2) * RAMP_UNIT) ** 2).astype(np.float64)


def _normalised(values: np.ndarray) -> np.ndarray:
    return 1 - (values - values.min()) / (values.max() - values.min() + 1e-4)


def lpat_labels(box: np.ndarray, rng: np.random.RandomState, quirks: bool = True) -> dict[str, np.ndarray]:
    """``AnchorTarget.get`` for a target ``box`` ``[x1, y1, x2, y2]`` in search-crop pixels.

    ``rng`` draws the random cells exactly as the official ``np.random`` calls do (the same
    ``RandomState`` seed gives the official maps). Returns ``label_cls2`` (1, 11, 11) float64,
    ``labelxff`` (4, 11, 11) float32, ``labelcls3`` and ``weightxff`` (1, 11, 11) float64.
    """
    target = np.asarray(box, dtype=np.float64)
    index = np.int32(np.minimum(SIZE - 1, np.maximum(0, (target - OFFSET) / STRIDE)))
    w = int(index[2] - index[0] + 1)
    h = int(index[3] - index[1] + 1)
    span = w // 2 + h // 2
    dist = _squared_distances(index)
    radius2 = (span * RAMP_UNIT / 1.5) ** 2

    weight = dist.copy()
    inside = weight < radius2
    if inside.any():
        weight[inside] = _normalised(weight[inside])
    weight[dist > radius2] = 0
    if not quirks:
        weight[dist == radius2] = 0
    strong = np.where(weight > 0.8)
    strong = _select(strong, len(strong[0]) // 4, rng)
    weight[strong] = 1.5

    radius3 = (span * RAMP_UNIT / 1.2) ** 2
    cls3 = np.zeros((SIZE, SIZE))
    inside3 = dist < radius3
    if inside3.any():
        cls3[inside3] = _normalised(dist[inside3])

    centres = (STRIDE * np.arange(SIZE) + OFFSET).astype(np.float64)
    xs = np.tile(centres, SIZE)  # cell r * 11 + c sits at x = centres[c], y = centres[r]
    ys = np.repeat(centres, SIZE)
    xff = np.zeros((4, SIZE, SIZE), dtype=np.float32)
    xff[0] = (xs - target[0]).reshape(SIZE, SIZE)
    xff[1] = (target[2] - xs).reshape(SIZE, SIZE)
    xff[2] = (ys - target[1]).reshape(SIZE, SIZE)
    xff[3] = (target[3] - ys).reshape(SIZE, SIZE)
    xff = xff / SCALE  # float32 throughout, and tanh written out, as the official `con`
    xff = (np.exp(xff) - np.exp(-xff)) / (np.exp(xff) + np.exp(-xff))

    cls2 = np.full((SIZE, SIZE), -1.0)
    r0, r1, c0, c1 = index[1] - h // 4, index[3] + 1 + h // 4, index[0] - w // 4, index[2] + 1 + w // 4
    if not quirks:
        r0, c0 = max(r0, 0), max(c0, 0)
    cls2[r0:r1, c0:c1] = -2
    cls2[index[1] + h // 4:index[3] + 1 - h // 4, index[0] + w // 4:index[2] + 1 - w // 4] = 1
    negatives = _select(np.where(cls2 == -1), int(np.count_nonzero(cls2 == 1) * 2.5), rng)
    cls2[negatives] = 0
    return {"label_cls2": cls2[None], "labelxff": xff, "labelcls3": cls3[None], "weightxff": weight[None]}


def _nll_mean(logp: torch.Tensor, label: torch.Tensor, cls: int, quirks: bool) -> torch.Tensor:
    chosen = torch.nonzero(label == cls).reshape(-1)
    if chosen.numel() == 0 or (quirks and chosen.numel() == 1):
        return logp.new_zeros(())
    return F.nll_loss(logp[chosen], label[chosen].long())


def decoded_boxes(loc: torch.Tensor) -> torch.Tensor:
    """``getcentercuda``: ``(B, 121, 4)`` x1, y1, x2, y2 in search-crop pixels from tanh-coded
    distances ``(B, 4, 11, 11)`` (left, right, top, bottom), clamped to ±0.99 before ``atanh``."""
    clamped = torch.where(loc <= -1, torch.full_like(loc, -0.99), torch.where(loc >= 1, torch.full_like(loc, 0.99), loc))
    shap = (torch.log(1 + clamped) - torch.log(1 - clamped)) / 2 * SCALE
    b, size = loc.shape[0], loc.shape[-1]
    centres = STRIDE * torch.arange(size, dtype=loc.dtype, device=loc.device) + OFFSET
    x = centres.repeat(size)
    y = centres.repeat_interleave(size)
    left, right, top, bottom = (shap[:, k].reshape(b, -1) for k in range(4))
    return torch.stack((x - left, y - top, x + right, y + bottom), dim=-1)


def iou_loss(pred: torch.Tensor, target: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """``IOULoss``: weighted mean of ``-log(IoU + 1e-6)`` over cells (weights ``(B, 1, 11, 11)``)."""
    target_area = (target[..., 2] - target[..., 0]) * (target[..., 3] - target[..., 1])
    pred_area = (pred[..., 2] - pred[..., 0]) * (pred[..., 3] - pred[..., 1])
    w_inter = (torch.min(pred[..., 2], target[..., 2]) - torch.max(pred[..., 0], target[..., 0])).clamp(min=0)
    h_inter = (torch.min(pred[..., 3], target[..., 3]) - torch.max(pred[..., 1], target[..., 1])).clamp(min=0)
    inter = w_inter * h_inter
    ious = (inter / (target_area + pred_area - inter + 1e-6)).clamp(min=0) + 1e-6
    losses = -torch.log(ious)
    weight = weight.reshape(losses.shape).to(losses.dtype)
    total = weight.sum()
    return (losses * weight).sum() / (total + 1e-6) if total > 0 else (losses * weight).sum()


@dataclass(frozen=True)
class LPATTraining:
    """LPAT's training rule: labels per sample (``labels``) and the loss per batch (``loss``).

    ``loc_weight``, ``cls_weight`` and ``w3``, ``w4``, ``w5`` are ``TRAIN.LOC_WEIGHT``,
    ``CLS_WEIGHT``, ``w3`` (IoU), ``w4`` (cls2), ``w5`` (cls3) of the official yaml.
    """

    name: ClassVar[str] = "lpat"
    label_keys: ClassVar[tuple[str, ...]] = ("label_cls2", "labelxff", "labelcls3", "weightxff")
    quirks: bool = True
    loc_weight: float = 2.0
    cls_weight: float = 1.0
    w3: float = 1.0
    w4: float = 1.0
    w5: float = 1.0

    def labels(self, box: np.ndarray, rng: np.random.RandomState) -> dict[str, np.ndarray]:
        """The label maps of one search crop whose target is ``box`` (x1, y1, x2, y2)."""
        return lpat_labels(box, rng, self.quirks)

    def loss(self, outputs: dict[str, torch.Tensor], batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        """``total_loss``, ``cls_loss``, ``loc_loss`` (and the two class terms) of the head's outputs."""
        cls2 = outputs["cls2"]
        b, two, h, w = cls2.shape
        logp = F.log_softmax(cls2.view(b, 2, two // 2, h, w).permute(0, 2, 3, 4, 1), dim=4).reshape(-1, 2)
        label = batch["label_cls2"].reshape(-1)
        cls_loss2 = (_nll_mean(logp, label, 1, self.quirks) * 0.5 + _nll_mean(logp, label, 0, self.quirks) * 0.5)
        cls3 = outputs["cls3"]
        cls_loss3 = F.binary_cross_entropy_with_logits(cls3, batch["labelcls3"].to(cls3.dtype))
        loc_loss = self.w3 * iou_loss(decoded_boxes(outputs["loc"]), decoded_boxes(batch["labelxff"].to(cls3.dtype)),
                                      batch["weightxff"])
        cls_loss = self.w4 * cls_loss2 + self.w5 * cls_loss3
        return {"loss": self.loc_weight * loc_loss + self.cls_weight * cls_loss, "cls_loss": cls_loss,
                "loc_loss": loc_loss, "cls2_loss": cls_loss2, "cls3_loss": cls_loss3}
