"""The one-layer post-norm transformer block of the vision4robotics enhancers (DETR style)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class PostNormBlock(nn.Module):
    """Attention + residual + LayerNorm, then FFN (ReLU) + residual + LayerNorm.

    The attention module is stored under ``attn_name`` (the official checkpoints use
    ``self_attn`` or ``multihead_attn``); the other names are the same in every official layer.
    """

    def __init__(self, d_model: int, nhead: int, dim_feedforward: int, dropout: float, attn_name: str) -> None:
        super().__init__()
        self.attn_name = attn_name
        setattr(self, attn_name, nn.MultiheadAttention(d_model, nhead, dropout=dropout))
        self.linear1 = nn.Linear(d_model, dim_feedforward)
        self.dropout = nn.Dropout(dropout)
        self.linear2 = nn.Linear(dim_feedforward, d_model)
        self.norm1 = nn.LayerNorm(d_model)
        self.norm2 = nn.LayerNorm(d_model)
        self.dropout1 = nn.Dropout(dropout)
        self.dropout2 = nn.Dropout(dropout)

    def block(self, query: torch.Tensor, key: torch.Tensor, value: torch.Tensor, residual: torch.Tensor) -> torch.Tensor:
        """Sequence-first (L, B, E) tensors; ``residual`` is the un-embedded query."""
        attended = getattr(self, self.attn_name)(query, key, value)[0]
        x = self.norm1(residual + self.dropout1(attended))
        return self.norm2(x + self.dropout2(self.linear2(self.dropout(F.relu(self.linear1(x))))))
