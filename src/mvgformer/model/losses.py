"""Training losses at every decoder layer (``docs/protocol.md`` section 2.2).

- 3D: L1 in mm over the positive (query, person) pairs, weighted by the 3D joint visibility;
- 2D: L1 in network-input pixels between each view's refined 2D joints and the person's
  projected ground truth, weighted by *that view's* 2D visibility. (The published code
  concatenates the weights view-major but the predictions query-major, so its weights are
  misaligned whenever visibility differs between views; here both are indexed (pair, view).)
- classification: sigmoid focal loss (alpha 0.25, gamma 2) on the 2 logits of every query,
  positives ``[0, 1]``, all others ``[0, 0]``; or (``ce_target: quality``) a quality target:
  an assigned query's second target is ``exp(-e / tau)``, e the MPJPE (mm) of its output pose at
  that layer (detached), with the quality focal loss of Li et al. 2020 (``|t - p|^2`` times the
  binary cross-entropy), so the score ranks a person's duplicates by their accuracy. With
  ``quality_from: step`` e is the error of the pose the learning-free last step makes of that
  output (what evaluation reports), so the score ranks what is reported.
- view (``weights.loss_view`` > 0, off by default): on frames with occlusion labels
  (``joints_2d_seen``, synthetic data with ``occlusion_labels``), ``-log`` of the triangulation
  weight that the views seeing a joint on its own person's pixels get together, over the joints
  at least two views see (one seeing view cannot triangulate alone): the fusion learns to move
  weight off occluded and out-of-view views, with no constraint on how it shares it among the
  views that see the joint.
All are normalised by the number of ground-truth persons in the (global) batch.
"""

from __future__ import annotations

from typing import Dict, List, Optional, Sequence

import torch
import torch.nn.functional as F
from torch import Tensor

LAYER_WEIGHTINGS = ("none", "exp", "linear", "final_only")


def inverse_sigmoid(x: Tensor, eps: float = 1e-5) -> Tensor:
    """``log(x / (1 - x))`` with the published clamping."""
    x = x.clamp(0, 1)
    return torch.log(x.clamp(min=eps) / (1 - x).clamp(min=eps))


def sigmoid_focal_loss(logits: Tensor, targets: Tensor, alpha: float = 0.25, gamma: float = 2.0) -> Tensor:
    """Element-wise sigmoid focal loss (Lin et al. 2017); same shape as ``logits``."""
    p = logits.sigmoid()
    ce = F.binary_cross_entropy_with_logits(logits, targets, reduction="none")
    p_t = p * targets + (1 - p) * (1 - targets)
    loss = ce * (1 - p_t) ** gamma
    if alpha >= 0:
        loss = loss * (alpha * targets + (1 - alpha) * (1 - targets))
    return loss


def quality_focal_loss(logits: Tensor, targets: Tensor, alpha: float = 0.25, beta: float = 2.0) -> Tensor:
    """Element-wise quality focal loss: ``BCE(p, t) * |t - p|^beta`` for soft targets ``t`` in
    [0, 1], weighted ``alpha`` where ``t > 0`` and ``1 - alpha`` where ``t = 0`` (as the focal
    loss); minimal at ``p = t``. Same shape as ``logits``."""
    p = logits.sigmoid()
    ce = F.binary_cross_entropy_with_logits(logits, targets, reduction="none")
    weight = torch.where(targets > 0, torch.full_like(p, alpha), torch.full_like(p, 1 - alpha))
    return ce * (targets - p).abs() ** beta * weight


def quality_targets(
    pair_poses_3d: Tensor, gt3: Tensor, vis3: Tensor, pair_query: Tensor, num_queries: int, tau: float
) -> Tensor:
    """(B, Q) classification targets ``exp(-e / tau)`` of the assigned queries (0 elsewhere).

    Args:
        pair_poses_3d: (B, R, J, 3) the pairs' output poses; gt3: (B, R, J, 3) their persons.
        vis3: (B, R, J) joint weights, 0 on padded pairs; pair_query: (B, R) long.
        num_queries: Q; tau: mm.
    Returns:
        (B, Q), detached: a query assigned to several persons takes its best one.
    """
    d = (pair_poses_3d.detach() - gt3).norm(dim=-1)  # (B, R, J)
    err = (d * vis3).sum(-1) / vis3.sum(-1).clamp(min=1)  # (B, R) MPJPE, mm
    q = torch.exp(-err / tau) * (vis3.sum(-1) > 0).to(err.dtype)  # padded pairs: 0
    out = q.new_zeros(q.shape[0], num_queries)
    return out.scatter_reduce(1, pair_query, q, reduce="amax", include_self=True)


def view_loss(pair_view_conf: Tensor, seen: Tensor, num_samples: float, eps: float = 1e-6) -> Tensor:
    """The occlusion term of one layer: ``-log sum_v w_v seen_v`` per (pair, joint).

    Args:
        pair_view_conf: (B, V, R, J) the pairs' triangulation weights (summing to 1 over V).
        seen: (B, V, R, J) bool, the views that see the pair's joint on its person's pixels
            (False on padded pairs).
        num_samples: number of ground-truth persons, >= 1.
    Returns:
        A scalar: the sum over the joints at least two views see (one seeing view cannot
        triangulate the joint alone, so the term does not push all weight onto it), divided by
        ``num_samples * J``.
    """
    s = seen.to(pair_view_conf.dtype)
    mass = (pair_view_conf * s).sum(1)  # (B, R, J) the weight on the views that see the joint
    counted = s.sum(1) >= 2  # (B, R, J)
    nll = -mass.clamp(min=eps).log()
    return torch.where(counted, nll, torch.zeros_like(nll)).sum() / (num_samples * seen.shape[-1])


def layer_weights(num_layers: int, method: str) -> List[float]:
    """Per-layer loss weights: ``none`` (all 1, published), ``exp`` (0.5^(N-1-l)),
    ``linear`` ((l+1)/N), ``final_only``."""
    if method not in LAYER_WEIGHTINGS:
        raise ValueError(f"layer weighting must be one of {LAYER_WEIGHTINGS}, got '{method}'")
    if method == "none":
        return [1.0] * num_layers
    if method == "exp":
        return [0.5 ** (num_layers - 1 - l) for l in range(num_layers)]
    if method == "linear":
        return [(l + 1) / num_layers for l in range(num_layers)]
    return [0.0] * (num_layers - 1) + [1.0]


def layer_losses(
    layer: Dict[str, Tensor],
    batch: Dict[str, Tensor],
    pair_batch: Tensor,
    pair_person: Tensor,
    pair_mask: Tensor,
    positives: Tensor,
    num_samples: float,
    pair_query: Optional[Tensor] = None,
    quality_tau: Optional[float] = None,
    quality_poses: Optional[Tensor] = None,
) -> Dict[str, Tensor]:
    """Losses of one layer.

    Args:
        layer: ``pair_poses_3d`` (B, R, J, 3), ``pair_poses_2d`` (B, V, R, J, 2) for the R
            padded positive pairs of each sample, ``logits`` (B, Q, 2).
        batch: ``poses_3d`` (B, P, J, 3), ``joints_vis`` (B, P, J), ``poses_2d``
            (B, V, P, J, 2), ``joints_2d_vis`` (B, V, P, J).
        pair_batch, pair_person: (B, R) long, the sample and person of each pair.
        pair_mask: (B, R) bool, real pairs (not padding).
        positives: (B, Q) float, 1 for queries with at least one positive pair.
        num_samples: number of ground-truth persons, >= 1.
        pair_query: (B, R) long, the query of each pair; with ``quality_tau`` (mm) the
            classification targets are :func:`quality_targets` and the loss the quality focal loss.
        quality_poses: (B, R, J, 3) the poses whose error sets the quality targets (default the
            layer's ``pair_poses_3d``; ``quality_from: step`` passes the last step's).
        The batch's optional ``joints_2d_seen`` (B, V, P, J) with the layer's
        ``pair_view_conf`` adds ``loss_view`` (:func:`view_loss`).
    Returns:
        ``loss_3d``, ``loss_2d``, ``loss_ce`` scalars (and ``loss_view``).
    """
    m = pair_mask.to(layer.logits.dtype)
    gt3 = batch["poses_3d"][pair_batch, pair_person]  # (B, R, J, 3)
    vis3 = batch["joints_vis"][pair_batch, pair_person].to(gt3.dtype) * m[..., None]  # (B, R, J)
    J = gt3.shape[-2]
    loss_3d = ((layer.pair_poses_3d - gt3).abs() * vis3[..., None]).sum() / (num_samples * J * 3)

    V = batch["poses_2d"].shape[1]
    vb = torch.arange(V, device=gt3.device)[None, :, None]  # (1, V, 1)
    gt2 = batch["poses_2d"][pair_batch[:, None, :], vb, pair_person[:, None, :]]  # (B, V, R, J, 2)
    vis2 = batch["joints_2d_vis"][pair_batch[:, None, :], vb, pair_person[:, None, :]].to(gt3.dtype)
    vis2 = vis2 * m[:, None, :, None]  # (B, V, R, J)
    loss_2d = ((layer.pair_poses_2d - gt2).abs() * vis2[..., None]).sum() / (num_samples * V * J * 2)
    loss_2d = torch.where(loss_2d > 1e5, torch.zeros_like(loss_2d), loss_2d)  # published divergence guard

    targets = torch.zeros_like(layer.logits)
    if quality_tau is None:
        targets[..., 1] = positives
        loss_ce = sigmoid_focal_loss(layer.logits, targets).sum() / num_samples
    else:
        if pair_query is None:
            raise ValueError("quality classification targets need pair_query")
        Q = layer.logits.shape[1]
        judged = layer.pair_poses_3d if quality_poses is None else quality_poses
        targets[..., 1] = quality_targets(judged, gt3, vis3, pair_query, Q, quality_tau)
        loss_ce = quality_focal_loss(layer.logits, targets).sum() / num_samples
    out = {"loss_3d": loss_3d, "loss_2d": loss_2d, "loss_ce": loss_ce}
    if "joints_2d_seen" in batch and layer.pair_view_conf is not None:
        seen = batch["joints_2d_seen"][pair_batch[:, None, :], vb, pair_person[:, None, :]]  # (B, V, R, J)
        out["loss_view"] = view_loss(layer.pair_view_conf, seen & pair_mask[:, None, :, None], num_samples)
    return out


def total_loss(
    per_layer: Sequence[Dict[str, Tensor]], weights: Dict[str, float], weighting: str = "none"
) -> Dict[str, Tensor]:
    """Weighted sum over layers and terms; also returns each term of the last layer and each
    layer's classification term (``loss_ce_layer<i>``). A term a layer lacks (``loss_view``
    without occlusion labels) counts only where its weight is 0, else it raises."""
    lw = layer_weights(len(per_layer), weighting)
    missing = [k for k, v in weights.items() if v and any(k not in terms for terms in per_layer)]
    if missing:  # only loss_view is optional
        raise ValueError(
            f"model.loss.weights: {missing} weighted but the batch gives no such term (loss_view needs training "
            "frames with occlusion labels: data.train.occlusion_labels=true, synthetic data)"
        )
    total = sum(w * sum(weights.get(k, 0.0) * terms[k] for k in terms) for w, terms in zip(lw, per_layer))
    out = {"loss": total}
    out.update({k: v.detach() for k, v in per_layer[-1].items()})
    out.update({f"loss_ce_layer{i}": terms["loss_ce"].detach() for i, terms in enumerate(per_layer)})
    return out
