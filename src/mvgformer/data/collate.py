"""Batching of multi-view samples with person padding.

Samples of one batch may hold different numbers of persons P (a Panoptic frame has the persons
it has). :func:`collate_samples` pads the person dimension of the ground truth with zeros (and
``False`` masks) to the largest P of the batch, or to a fixed ``max_people``; every other tensor
is stacked, and ``meta`` stays a list of dicts. All samples of a batch have the same number of
views V (a batch of mixed counts is refused). Person-indexed keys and their person dimension:

| key | per-sample shape | person dim |
|---|---|---|
| ``poses_3d`` | (P, J, 3) | 0 |
| ``joints_vis`` | (P, J) | 0 |
| ``person_valid`` | (P,) | 0 |
| ``poses_2d`` | (V, P, J, 2) | 1 |
| ``joints_2d_vis`` | (V, P, J) | 1 |
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence

import torch
from torch import Tensor
from torch.utils.data import default_collate

from .contract import LIST_KEYS, PERSON_DIM


def pad_persons(value: Tensor, dim: int, size: int) -> Tensor:
    """Zero-pad (``False`` for bool) ``value`` along ``dim`` to ``size``."""
    missing = size - value.shape[dim]
    if missing == 0:
        return value
    shape = list(value.shape)
    shape[dim] = missing
    return torch.cat([value, value.new_zeros(shape)], dim)


def collate_samples(samples: Sequence[Dict[str, Any]], max_people: Optional[int] = None) -> Dict[str, Any]:
    """Collate samples into a batch (leading dimension B), padding persons.

    Args:
        samples: B sample dicts of the data contract.
        max_people: pad to exactly this many persons (a sample with more raises); None pads to
            the largest number of persons in the batch.
    Returns:
        The batch: person-indexed tensors (B, P, ...) / (B, V, P, ...), other tensors stacked,
        ``meta`` a list of B dicts.
    """
    if not samples:
        raise ValueError("collate_samples: empty batch")
    views = sorted({int(s["images"].shape[0]) for s in samples if "images" in s})
    if len(views) > 1:
        raise ValueError(
            f"collate_samples: the samples of a batch have {views} views; a batch holds one view count "
            f"(frames {[s.get('meta', {}).get('frame') for s in samples]}; a set whose views vary per frame "
            "is batched by mvgformer.data.grouped_batches.ViewCountBatchSampler, as MultiViewDataModule does)"
        )
    counts = [int(s["person_valid"].shape[0]) for s in samples if "person_valid" in s]
    size = max(counts, default=0)
    if max_people is not None:
        if size > int(max_people):
            raise ValueError(
                f"collate_samples: a sample has {size} persons, more than max_people={max_people} "
                f"(frames {[s.get('meta') for s in samples if int(s['person_valid'].shape[0]) > int(max_people)][:1]})"
            )
        size = int(max_people)
    batch: Dict[str, Any] = {}
    for key in samples[0]:
        values = [s[key] for s in samples]
        if key in LIST_KEYS:
            batch[key] = list(values)
        elif key in PERSON_DIM:
            batch[key] = torch.stack([pad_persons(v, PERSON_DIM[key], size) for v in values])
        else:
            batch[key] = default_collate(values)
    return batch


class PadCollate:
    """A picklable ``collate_fn`` (for DataLoader workers) calling :func:`collate_samples`."""

    def __init__(self, max_people: Optional[int] = None) -> None:
        self.max_people = max_people

    def __call__(self, samples: List[Dict[str, Any]]) -> Dict[str, Any]:
        return collate_samples(samples, self.max_people)

    def __repr__(self) -> str:
        return f"PadCollate(max_people={self.max_people})"
