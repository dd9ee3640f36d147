"""Hungarian matching and the losses of eqs. (8)-(10)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from scipy.optimize import linear_sum_assignment


def cxcywh_to_xyxy(b: torch.Tensor) -> torch.Tensor:
    cx, cy, w, h = b.unbind(-1)
    return torch.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], -1)


def generalized_iou(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Pairwise GIoU of xyxy boxes, [N, M]."""
    area_a = (a[:, 2] - a[:, 0]).clamp(min=0) * (a[:, 3] - a[:, 1]).clamp(min=0)
    area_b = (b[:, 2] - b[:, 0]).clamp(min=0) * (b[:, 3] - b[:, 1]).clamp(min=0)
    lt = torch.max(a[:, None, :2], b[None, :, :2])
    rb = torch.min(a[:, None, 2:], b[None, :, 2:])
    inter = (rb - lt).clamp(min=0).prod(-1)
    union = area_a[:, None] + area_b[None, :] - inter
    iou = inter / union.clamp(min=1e-9)
    lt = torch.min(a[:, None, :2], b[None, :, :2])
    rb = torch.max(a[:, None, 2:], b[None, :, 2:])
    hull = (rb - lt).clamp(min=0).prod(-1)
    return iou - (hull - union) / hull.clamp(min=1e-9)


class Weights:
    """The γs of eq. (10) and the matching costs (DETR's defaults)."""

    def __init__(self, cls: float = 2.0, l1: float = 5.0, giou: float = 2.0, adj: float = 1.0,
                 no_object: float = 0.1):
        self.cls, self.l1, self.giou, self.adj, self.no_object = cls, l1, giou, adj, no_object


@torch.no_grad()
def hungarian(logits: torch.Tensor, boxes: torch.Tensor, targets: list[dict], w: Weights):
    """Per image (query indices, target indices) minimising class + L1 + GIoU cost."""
    out = []
    prob = logits.softmax(-1)
    for b, t in enumerate(targets):
        n = len(t["labels"])
        if n == 0:
            empty = torch.empty(0, dtype=torch.long, device=logits.device)
            out.append((empty, empty))
            continue
        c_cls = -prob[b][:, t["labels"]]
        c_l1 = torch.cdist(boxes[b], t["boxes"], p=1)
        c_giou = -generalized_iou(cxcywh_to_xyxy(boxes[b]), cxcywh_to_xyxy(t["boxes"]))
        cost = w.cls * c_cls + w.l1 * c_l1 + w.giou * c_giou
        qi, ti = linear_sum_assignment(cost.cpu().numpy())
        out.append((torch.as_tensor(qi, dtype=torch.long, device=logits.device),
                    torch.as_tensor(ti, dtype=torch.long, device=logits.device)))
    return out


def detection_losses(out: dict, targets: list[dict], match, w: Weights, num_classes: int):
    """Weighted cross-entropy (eq. 8, small no-object weight), L1 and GIoU over matched boxes."""
    logits, boxes = out["logits"], out["boxes"]
    bsz, q, _ = logits.shape
    cls_target = torch.full((bsz, q), num_classes, dtype=torch.long, device=logits.device)
    for b, (qi, ti) in enumerate(match):
        cls_target[b, qi] = targets[b]["labels"][ti]
    weight = torch.ones(num_classes + 1, device=logits.device)
    weight[-1] = w.no_object
    l_cls = F.cross_entropy(logits.transpose(1, 2), cls_target, weight=weight)
    n_boxes = max(1, sum(len(qi) for qi, _ in match))
    src = torch.cat([boxes[b, qi] for b, (qi, _) in enumerate(match)])
    tgt = torch.cat([targets[b]["boxes"][ti] for b, (_, ti) in enumerate(match)])
    l_l1 = F.l1_loss(src, tgt, reduction="sum") / n_boxes
    l_giou = (1 - torch.diag(generalized_iou(cxcywh_to_xyxy(src), cxcywh_to_xyxy(tgt)))).sum() / n_boxes
    return l_cls, l_l1, l_giou


def adjacency_loss(adj_logits: torch.Tensor, targets: list[dict], match) -> torch.Tensor:
    """Eq. (9): binary cross-entropy over the matched sub-matrix A_m only (diagonal excluded)."""
    terms, count = [], 0
    for b, (qi, ti) in enumerate(match):
        n = len(qi)
        if n < 2:
            continue
        pred = adj_logits[b][qi][:, qi]
        gt = targets[b]["rel"][ti][:, ti]
        off = ~torch.eye(n, dtype=torch.bool, device=pred.device)
        terms.append(F.binary_cross_entropy_with_logits(pred[off], gt[off], reduction="sum"))
        count += n * (n - 1)
    if not terms:
        return adj_logits.sum() * 0.0
    return torch.stack(terms).sum() / count


def total_loss(outs: list[dict], targets: list[dict], w: Weights, num_classes: int, gamma_adj: float):
    """Eq. (10) over the last decoder layer plus DETR's auxiliary box/class losses."""
    parts = {"cls": 0.0, "l1": 0.0, "giou": 0.0}
    total = 0.0
    last_match = None
    for out in outs:
        match = hungarian(out["logits"], out["boxes"], targets, w)
        l_cls, l_l1, l_giou = detection_losses(out, targets, match, w, num_classes)
        total = total + w.cls * l_cls + w.l1 * l_l1 + w.giou * l_giou
        last_match = match
    parts = {"cls": l_cls.item(), "l1": l_l1.item(), "giou": l_giou.item()}
    l_adj = adjacency_loss(outs[-1]["adj_logits"], targets, last_match)
    parts["adj"] = l_adj.item()
    if gamma_adj > 0:
        total = total + gamma_adj * l_adj
    return total, parts, last_match
