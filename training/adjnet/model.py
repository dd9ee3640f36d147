"""Adj-Net (DUQIM-Net, Sec. IV-A), scaled to train on a CPU.

A small convolutional backbone, a transformer encoder and decoder with `q`
learned queries, a box head (cx, cy, w, h, normalised), a class head on
x'_d = x_d ∪ x_b with an extra "no object" class, and the adjacency head of
eqs. (5)-(6):

    χ'_e = g(x_eᵀ) ∪ x_b,   A_p = σ(f₁(χ'_e)ᵀ f₂(χ'_e) / h)

where g maps the e encoder tokens of each hidden channel to q values (so the
input size is fixed). With `adj_decoder_features` (default on) χ'_e also
carries x_d: the decoder state has attended to the object's own pixels, which
the paper's encoder-only head must recover through g; `--paper-head` turns it
off. Box centres are offsets from a learned reference point per query
(Deformable DETR's trick), which converges much faster from scratch.

ONNX contract: input `image` float32 [B, C, 240, 320]: C = 3, RGB in 0..255,
or C = 4 (`in_channels=4`, `--depth`), RGB then depth in metres (0 = no reading),
as the grasp network's `rgbd` (normalisation happens inside); outputs `class_logits` [B, q, c+1] (last =
no object), `boxes` [B, q, 4] normalised cx, cy, w, h, and `adjacency`
[B, q, q] with adjacency[b, i, j] = P(query i rests directly on query j).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

INPUT_H, INPUT_W = 240, 320
MEAN = (0.485, 0.456, 0.406)
STD = (0.229, 0.224, 0.225)


def normalise_depth(d: torch.Tensor) -> torch.Tensor:
    """Depth [B, 1, H, W] in metres → relative to its mean over valid pixels, in decimetres, clipped to ±3,
    0 where there is no reading: the grasp network's normalisation. Relative depth carries what rests on
    what (a top is nearer the camera than its support) without depending on the camera's height."""
    valid = (d > 0).float()
    mean = (d * valid).sum(dim=(2, 3), keepdim=True) / valid.sum(dim=(2, 3), keepdim=True).clamp(min=1.0)
    return ((d - mean) * 10.0 * valid).clamp(-3.0, 3.0)


def conv_bn(cin: int, cout: int, stride: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)
    )


class Backbone(nn.Module):
    """120×160 → 15×20 feature map (stride 8 on the pooled image)."""

    def __init__(self, hidden: int, in_channels: int = 3):
        super().__init__()
        self.body = nn.Sequential(
            conv_bn(in_channels, 24, 2),
            conv_bn(24, 48, 2),
            conv_bn(48, 48, 1),
            conv_bn(48, 96, 2),
            conv_bn(96, 96, 1),
        )
        self.proj = nn.Conv2d(96, hidden, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(self.body(x))


def sine_position(h: int, w: int, dim: int) -> torch.Tensor:
    """DETR's fixed 2-D sine embedding, [h*w, dim]."""
    half = dim // 2
    ys = (torch.arange(h, dtype=torch.float32) + 0.5) / h * 2 * math.pi
    xs = (torch.arange(w, dtype=torch.float32) + 0.5) / w * 2 * math.pi
    t = 10000 ** (2 * (torch.arange(half // 2, dtype=torch.float32)) / half)
    py = ys[:, None] / t
    px = xs[:, None] / t
    py = torch.cat([py.sin(), py.cos()], 1)  # [h, half]
    px = torch.cat([px.sin(), px.cos()], 1)  # [w, half]
    pos = torch.cat([py[:, None, :].expand(h, w, half), px[None, :, :].expand(h, w, half)], 2)
    return pos.reshape(h * w, dim)


class EncoderLayer(nn.Module):
    def __init__(self, d: int, heads: int, ffn: int, dropout: float):
        super().__init__()
        self.attn = nn.MultiheadAttention(d, heads, dropout=dropout, batch_first=True)
        self.ff = nn.Sequential(nn.Linear(d, ffn), nn.ReLU(inplace=True), nn.Dropout(dropout), nn.Linear(ffn, d))
        self.n1, self.n2 = nn.LayerNorm(d), nn.LayerNorm(d)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, pos: torch.Tensor) -> torch.Tensor:
        q = x + pos
        x = self.n1(x + self.drop(self.attn(q, q, x, need_weights=False)[0]))
        return self.n2(x + self.drop(self.ff(x)))


class DecoderLayer(nn.Module):
    def __init__(self, d: int, heads: int, ffn: int, dropout: float):
        super().__init__()
        self.self_attn = nn.MultiheadAttention(d, heads, dropout=dropout, batch_first=True)
        self.cross = nn.MultiheadAttention(d, heads, dropout=dropout, batch_first=True)
        self.ff = nn.Sequential(nn.Linear(d, ffn), nn.ReLU(inplace=True), nn.Dropout(dropout), nn.Linear(ffn, d))
        self.n1, self.n2, self.n3 = nn.LayerNorm(d), nn.LayerNorm(d), nn.LayerNorm(d)
        self.drop = nn.Dropout(dropout)

    def forward(self, t: torch.Tensor, qpos: torch.Tensor, mem: torch.Tensor, pos: torch.Tensor) -> torch.Tensor:
        q = t + qpos
        t = self.n1(t + self.drop(self.self_attn(q, q, t, need_weights=False)[0]))
        t = self.n2(t + self.drop(self.cross(t + qpos, mem + pos, mem, need_weights=False)[0]))
        return self.n3(t + self.drop(self.ff(t)))


def mlp(dims: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(dims[:-1], dims[1:]):
        layers += [nn.Linear(a, b), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers[:-1])


def inverse_sigmoid(x: torch.Tensor, eps: float = 1e-5) -> torch.Tensor:
    x = x.clamp(eps, 1 - eps)
    return torch.log(x / (1 - x))


class AdjNet(nn.Module):
    """Detector + adjacency head; `forward` returns per-decoder-layer outputs in training."""

    def __init__(
        self,
        num_classes: int = 1,
        queries: int = 32,
        hidden: int = 128,
        enc_layers: int = 2,
        dec_layers: int = 3,
        heads: int = 4,
        ffn: int = 256,
        dropout: float = 0.0,
        adj_decoder_features: bool = True,
        in_channels: int = 3,
    ):
        super().__init__()
        if in_channels not in (3, 4):
            raise ValueError(f"in_channels {in_channels}: Adj-Net takes RGB (3) or RGB-D (4)")
        self.config = dict(
            num_classes=num_classes, queries=queries, hidden=hidden, enc_layers=enc_layers,
            dec_layers=dec_layers, heads=heads, ffn=ffn, dropout=dropout,
            adj_decoder_features=adj_decoder_features, in_channels=in_channels,
        )
        self.in_channels = in_channels
        self.hidden = hidden
        self.queries = queries
        self.adj_decoder_features = adj_decoder_features
        self.register_buffer("mean", torch.tensor(MEAN).view(1, 3, 1, 1) * 255)
        self.register_buffer("std", torch.tensor(STD).view(1, 3, 1, 1) * 255)
        self.backbone = Backbone(hidden, in_channels)
        self.grid = (INPUT_H // 16, INPUT_W // 16)  # 15 × 20 tokens
        tokens = self.grid[0] * self.grid[1]
        self.register_buffer("pos", sine_position(*self.grid, hidden)[None])
        self.encoder = nn.ModuleList(EncoderLayer(hidden, heads, ffn, dropout) for _ in range(enc_layers))
        self.decoder = nn.ModuleList(DecoderLayer(hidden, heads, ffn, dropout) for _ in range(dec_layers))
        self.query_pos = nn.Embedding(queries, hidden)
        self.reference = nn.Linear(hidden, 2)
        self.box_head = mlp([hidden, hidden, hidden, 4])
        self.class_head = mlp([hidden + 4, hidden, num_classes + 1])
        # Adjacency head: g over the token axis (e -> q), then f1, f2 keep the width.
        self.g = mlp([tokens, 2 * queries, queries])
        width = hidden + 4 + (hidden if adj_decoder_features else 0)
        self.f1 = mlp([width, width, width])
        self.f2 = mlp([width, width, width])
        self.adj_scale = float(hidden)
        nn.init.constant_(self.box_head[-1].weight, 0.0)
        nn.init.constant_(self.box_head[-1].bias, 0.0)
        nn.init.uniform_(self.reference.bias, -1.5, 1.5)

    def boxes_from(self, xd: torch.Tensor, ref: torch.Tensor) -> torch.Tensor:
        d = self.box_head(xd)
        centre = torch.sigmoid(inverse_sigmoid(ref) + d[..., :2])
        size = torch.sigmoid(d[..., 2:] - 2.0)
        return torch.cat([centre, size], -1)

    def normalise(self, image: torch.Tensor) -> torch.Tensor:
        """The backbone's input: ImageNet-normalised RGB (and normalised depth), 2× average-pooled."""
        x = (image[:, :3] - self.mean) / self.std
        if self.in_channels == 4:
            x = torch.cat([x, normalise_depth(image[:, 3:4])], 1)
        return F.avg_pool2d(x, 2)

    def features(self, image: torch.Tensor):
        x = self.normalise(image)
        f = self.backbone(x)
        b = f.shape[0]
        xe = f.flatten(2).transpose(1, 2)  # [B, e, h]
        pos = self.pos.expand(b, -1, -1)
        for layer in self.encoder:
            xe = layer(xe, pos)
        qpos = self.query_pos.weight[None].expand(b, -1, -1)
        ref = torch.sigmoid(self.reference(qpos))
        t = torch.zeros_like(qpos)
        states = []
        for layer in self.decoder:
            t = layer(t, qpos, xe, pos)
            states.append(t)
        return xe, states, ref

    def heads(self, xe: torch.Tensor, xd: torch.Tensor, ref: torch.Tensor):
        xb = self.boxes_from(xd, ref)
        logits = self.class_head(torch.cat([xd, xb], -1))
        chi = self.g(xe.transpose(1, 2)).transpose(1, 2)  # [B, q, h]
        parts = [chi, xb] + ([xd] if self.adj_decoder_features else [])
        chi = torch.cat(parts, -1)
        adj_logits = self.f1(chi) @ self.f2(chi).transpose(1, 2) / self.adj_scale
        return logits, xb, adj_logits

    def with_depth(self) -> "AdjNet":
        """An RGB-D model that computes exactly what this RGB model does: every weight copied, the first
        convolution's depth column zero. Training then learns what depth adds, from this model's figures."""
        if self.in_channels != 3:
            raise ValueError("the model already takes depth")
        wide = AdjNet(**{**self.config, "in_channels": 4})
        state = self.state_dict()
        key = "backbone.body.0.0.weight"
        w = state[key]
        state[key] = torch.cat([w, torch.zeros_like(w[:, :1])], 1)
        wide.load_state_dict(state)
        return wide

    def forward(self, image: torch.Tensor):
        """Inference: (class_logits, boxes, adjacency probabilities)."""
        xe, states, ref = self.features(image)
        logits, boxes, adj_logits = self.heads(xe, states[-1], ref)
        return logits, boxes, torch.sigmoid(adj_logits)

    def forward_train(self, image: torch.Tensor):
        """Training: the last layer's outputs (with adjacency logits) and auxiliary ones."""
        xe, states, ref = self.features(image)
        outs = []
        for k, xd in enumerate(states):
            xb = self.boxes_from(xd, ref)
            if k == len(states) - 1:
                logits, xb, adj = self.heads(xe, xd, ref)
                outs.append({"logits": logits, "boxes": xb, "adj_logits": adj})
            else:
                outs.append({"logits": self.class_head(torch.cat([xd, xb], -1)), "boxes": xb})
        return outs
