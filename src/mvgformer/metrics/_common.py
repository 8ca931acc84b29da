"""Shared pieces of the evaluation metrics: input checks, process rank, greedy matching.

The greedy "first claim" walk of the published protocol (``mvgformer-reference.md`` 4.1) is::

    claimed = set()
    for match in matches_sorted_by_score:
        if match.mpjpe < t and match.gt_id not in claimed:
            TP; claimed.add(match.gt_id)
        else:
            FP

A match with ``mpjpe >= t`` never claims. So among the candidates (``mpjpe < t``) the true
positives are exactly the first candidate of each ground-truth id in sorted order, which
:func:`first_claims` finds with one ``scatter_reduce`` instead of a Python loop.
"""
from __future__ import annotations

from typing import Any, Optional, Sequence, Tuple

import torch
from torch import Tensor

# Frame keys given by the user must stay below this bound; automatic keys live above it.
AUTO_KEY_BASE = 1 << 62
# Instance ids are ``rank << RANK_SHIFT | frame counter``: unique across processes.
RANK_SHIFT = 40


def as_tensor(name: str, value: Any, device: torch.device) -> Tensor:
    """Turn ``value`` (tensor or array-like) into a tensor on ``device``, detached."""
    if isinstance(value, Tensor):
        return value.detach().to(device)
    try:
        return torch.as_tensor(value, device=device)
    except (TypeError, ValueError, RuntimeError) as err:
        raise ValueError(f"{name}: expected a tensor, got {type(value).__name__}") from err


def check_shape(name: str, x: Tensor, expected: Sequence[Tuple[str, Optional[int]]]) -> None:
    """Raise a ValueError unless ``x`` has ``len(expected)`` dims of the expected sizes.

    Args:
        name: argument name used in the message.
        x: the tensor to check.
        expected: per dimension ``(symbol, size)``; ``size`` None accepts any size.
    """
    symbols = ", ".join(s for s, _ in expected)
    wanted = ", ".join(s if n is None else str(n) for s, n in expected)
    if x.ndim != len(expected) or any(n is not None and x.shape[i] != n for i, (_, n) in enumerate(expected)):
        raise ValueError(f"{name}: expected shape ({symbols}) = ({wanted}), got {tuple(x.shape)}")


def check_float(name: str, x: Tensor) -> None:
    """Raise a ValueError unless ``x`` has a floating point dtype."""
    if not x.is_floating_point():
        raise ValueError(f"{name}: expected a floating point tensor, got dtype {x.dtype}")


def as_mask(name: str, x: Tensor) -> Tensor:
    """Return ``x`` as a bool mask; integer 0/1 tensors are accepted, floats are refused."""
    if x.dtype == torch.bool:
        return x
    if x.is_floating_point() or x.is_complex():
        raise ValueError(f"{name}: expected a bool mask, got dtype {x.dtype}")
    return x != 0


def check_finite(name: str, x: Tensor, mask: Tensor) -> None:
    """Raise a ValueError if ``x`` holds NaN or inf where ``mask`` is True.

    Args:
        x: (*S, *E) values.
        mask: (*S) bool, broadcast over the trailing dims ``E`` of ``x``.
    """
    bad = ~torch.isfinite(x)
    while bad.ndim > mask.ndim:
        bad = bad.any(-1)
    bad = bad & mask
    if bool(bad.any()):
        where = tuple(int(i) for i in bad.nonzero()[0])
        raise ValueError(f"{name}: NaN or inf coordinates/values at index {where} (of a valid entry)")


def global_rank() -> int:
    """The process rank in the default group, 0 when torch.distributed is not initialised."""
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        return int(torch.distributed.get_rank())
    return 0


def lexsort_desc_score(score: Tensor, *keys: Tensor) -> Tensor:
    """Order by ``score`` descending, ties by ``keys`` ascending (first key most significant).

    Args:
        score: (M,) float scores.
        keys: each (M,) integer tie-break keys.
    Returns:
        (M,) int64 permutation.
    """
    order = torch.arange(score.numel(), device=score.device)
    for key in reversed(keys):  # least significant first, each sort stable
        order = order[torch.sort(key[order], stable=True).indices]
    return order[torch.sort(-score[order], stable=True).indices]


def first_claims(gt_id: Tensor, candidate: Tensor) -> Tensor:
    """True positives of the greedy first-claim walk, for several thresholds at once.

    Args:
        gt_id: (M,) int64 dense ground-truth ids of the matches, in sorted (walk) order.
        candidate: (T, M) bool, ``mpjpe < threshold_t`` per threshold.
    Returns:
        (T, M) bool: the first candidate of each ground-truth id, per threshold.
    """
    num_t, m = candidate.shape
    if m == 0:
        return candidate.clone()
    num_gt = int(gt_id.max()) + 1
    pos = torch.arange(m, device=gt_id.device).expand(num_t, m)  # (T, M)
    pos_cand = torch.where(candidate, pos, torch.full_like(pos, m))
    ids = gt_id.expand(num_t, m)  # (T, M)
    first = torch.full((num_t, num_gt), m, dtype=torch.long, device=gt_id.device)
    first = first.scatter_reduce(1, ids, pos_cand, reduce="amin", include_self=True)  # (T, G)
    return candidate & (first.gather(1, ids) == pos)
