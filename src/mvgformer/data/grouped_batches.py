"""Batches of one view count: the batch sampler of sets whose frames differ in their views.

A frame of :class:`~mvgformer.data.AnyRigDataset` has its own number of views V (fixed by its
seed and index), and a batch stacks (B, V, ...) tensors, so a batch may hold only frames of
one V. :class:`ViewCountBatchSampler` groups the indices by their count and cuts each group
into batches; nothing about a frame depends on the batch size or the number of processes.

One epoch's batches, the same list on every process:

1. the indices of each view count, in index order, shuffled (``shuffle``) by
   ``default_rng([seed, epoch])``, groups taken in ascending count;
2. each group cut into batches of ``batch_size`` (the last one of a group shorter, or dropped
   with ``drop_last``);
3. the batches in a random order from the same generator (``shuffle``), else by their first index;
4. across ``num_replicas`` processes: the list is cut to (``drop_last``) or padded by repeating
   its first batches to a multiple of ``num_replicas``, and process ``rank`` takes batches
   ``rank, rank + num_replicas, ...``; so the shares are disjoint up to that padding (a padded
   frame is evaluated twice, which the metrics drop by its frame index) and every process runs
   the same number of steps.

Under Lightning's DDP the trainer injects a ``DistributedSampler`` through the ``sampler``
argument (its re-instantiation of a ``BatchSampler`` subclass); the process count and rank are
then read from it, and ``set_epoch`` reaches this sampler through its ``sampler`` attribute.
"""

from __future__ import annotations

from typing import Iterator, List, Optional, Sequence

import numpy as np
from torch.utils.data import BatchSampler, Sampler
from torch.utils.data.distributed import DistributedSampler


class _EpochCounter(Sampler[int]):
    """All indices in order; only holds the epoch that Lightning sets (``set_epoch``)."""

    def __init__(self, size: int) -> None:
        self.size, self.epoch = int(size), 0

    def __iter__(self) -> Iterator[int]:
        return iter(range(self.size))

    def __len__(self) -> int:
        return self.size

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)


class ViewCountBatchSampler(BatchSampler):
    """Batches whose frames share their view count (see the module docstring).

    Args:
        sampler: None, or the ``DistributedSampler`` Lightning injects under DDP (its
            ``num_replicas`` / ``rank`` then win); its indices are not used.
        batch_size: frames per batch (per process). drop_last: drop each group's short batch.
        view_counts: (N,) the view count of every index.
        shuffle: shuffle within groups and the batch order, per epoch.
        seed: the shuffling seed (with the epoch).
        num_replicas, rank: the process count and this process's rank.
    """

    def __init__(
        self,
        sampler: Optional[Sampler] = None,
        batch_size: int = 1,
        drop_last: bool = False,
        view_counts: Sequence[int] = (),
        shuffle: bool = False,
        seed: int = 0,
        num_replicas: int = 1,
        rank: int = 0,
    ) -> None:
        counts = np.asarray(view_counts, dtype=np.int64).reshape(-1)
        if counts.size == 0:
            raise ValueError("ViewCountBatchSampler: view_counts is empty (a dataset of no frames)")
        if int(batch_size) < 1:
            raise ValueError(f"ViewCountBatchSampler: batch_size must be >= 1, got {batch_size}")
        if isinstance(sampler, DistributedSampler):
            num_replicas, rank = sampler.num_replicas, sampler.rank
        if not 0 <= int(rank) < int(num_replicas):
            raise ValueError(f"ViewCountBatchSampler: need 0 <= rank < num_replicas, got {rank} and {num_replicas}")
        self.sampler = sampler if sampler is not None else _EpochCounter(counts.size)
        self.batch_size, self.drop_last = int(batch_size), bool(drop_last)
        self.view_counts, self.shuffle, self.seed = counts, bool(shuffle), int(seed)
        self.num_replicas, self.rank = int(num_replicas), int(rank)

    @property
    def epoch(self) -> int:
        return int(getattr(self.sampler, "epoch", 0))

    def all_batches(self, epoch: Optional[int] = None) -> List[List[int]]:
        """Every process's batches of one epoch, before the split between processes (steps 1-3)."""
        rng = np.random.default_rng([self.seed, self.epoch if epoch is None else int(epoch)])
        batches: List[List[int]] = []
        for count in np.unique(self.view_counts):
            group = np.flatnonzero(self.view_counts == count)
            if self.shuffle:
                group = rng.permutation(group)
            for start in range(0, group.size, self.batch_size):
                batch = group[start : start + self.batch_size]
                if len(batch) == self.batch_size or not self.drop_last:
                    batches.append([int(i) for i in batch])
        if self.shuffle:
            batches = [batches[i] for i in rng.permutation(len(batches))]
        else:
            batches.sort(key=lambda b: b[0])
        return batches

    def rank_batches(self, epoch: Optional[int] = None) -> List[List[int]]:
        """This process's batches of one epoch (step 4)."""
        batches, n = self.all_batches(epoch), self.num_replicas
        if n == 1:
            return batches
        if self.drop_last:
            batches = batches[: len(batches) - len(batches) % n]
        else:
            short = -len(batches) % n
            batches = batches + [batches[i % len(batches)] for i in range(short)]
        return batches[self.rank :: n]

    def __iter__(self) -> Iterator[List[int]]:
        return iter(self.rank_batches())

    def __len__(self) -> int:
        return len(self.rank_batches(0))
