"""ViewCountBatchSampler: batches of one view count, every frame once per epoch, the same
epoch from the same (seed, epoch), disjoint equal shares per process, and Lightning's epoch
and distributed-sampler hand-over. References are plain numpy counts of the view groups."""

from __future__ import annotations

import numpy as np
import pytest
from lightning.fabric.utilities.data import _set_sampler_epoch
from torch.utils.data import DataLoader
from torch.utils.data.distributed import DistributedSampler

from mvgformer.data.grouped_batches import ViewCountBatchSampler

COUNTS = np.random.default_rng(0).integers(3, 11, 101)  # 101 frames of 3-10 views


def _expected_batches(counts, batch_size, drop_last=False):
    """sum over view counts of ceil(n / B) (floor with drop_last)."""
    sizes = np.unique(counts, return_counts=True)[1]
    return int(sum(n // batch_size if drop_last else -(-n // batch_size) for n in sizes))


@pytest.mark.parametrize("batch_size", [1, 2, 4, 7])
@pytest.mark.parametrize("shuffle", [False, True])
def test_every_frame_once_in_batches_of_one_count(batch_size, shuffle):
    sampler = ViewCountBatchSampler(batch_size=batch_size, view_counts=COUNTS, shuffle=shuffle, seed=3)
    batches = list(sampler)
    assert sorted(i for b in batches for i in b) == list(range(len(COUNTS)))
    assert all(len(set(COUNTS[b])) == 1 and 1 <= len(b) <= batch_size for b in batches)
    assert len(batches) == len(sampler) == _expected_batches(COUNTS, batch_size)
    if not shuffle:  # served in order: batches by first frame, frames ascending
        assert [b[0] for b in batches] == sorted(b[0] for b in batches)
        assert all(b == sorted(b) for b in batches)


def test_drop_last_keeps_only_full_batches():
    batches = list(ViewCountBatchSampler(batch_size=4, drop_last=True, view_counts=COUNTS))
    assert all(len(b) == 4 for b in batches) and len(batches) == _expected_batches(COUNTS, 4, drop_last=True)


def test_an_epoch_is_fixed_by_seed_and_epoch():
    a = ViewCountBatchSampler(batch_size=3, view_counts=COUNTS, shuffle=True, seed=5)
    b = ViewCountBatchSampler(batch_size=3, view_counts=COUNTS, shuffle=True, seed=5)
    assert a.all_batches(0) == b.all_batches(0) and a.all_batches(4) == b.all_batches(4)
    assert a.all_batches(0) != a.all_batches(1)
    other = ViewCountBatchSampler(batch_size=3, view_counts=COUNTS, shuffle=True, seed=6)
    assert a.all_batches(0) != other.all_batches(0)


def test_lightning_sets_the_epoch_through_the_sampler_attribute():
    sampler = ViewCountBatchSampler(batch_size=3, view_counts=COUNTS, shuffle=True, seed=5)
    loader = DataLoader(range(len(COUNTS)), batch_sampler=sampler, collate_fn=list)
    _set_sampler_epoch(loader, 2)  # what Lightning's fit loop calls at each epoch start
    assert sampler.epoch == 2 and list(sampler) == sampler.rank_batches(2) != sampler.rank_batches(0)


@pytest.mark.parametrize("num_replicas", [2, 3])
@pytest.mark.parametrize("drop_last", [False, True])
def test_processes_take_disjoint_equal_shares(num_replicas, drop_last):
    shares = [
        ViewCountBatchSampler(
            batch_size=2,
            drop_last=drop_last,
            view_counts=COUNTS,
            shuffle=True,
            seed=1,
            num_replicas=num_replicas,
            rank=r,
        ).rank_batches(3)
        for r in range(num_replicas)
    ]
    assert len({len(s) for s in shares}) == 1  # every process runs the same number of steps
    total = _expected_batches(COUNTS, 2, drop_last)
    if drop_last:
        frames = [i for s in shares for b in s for i in b]
        assert len(frames) == len(set(frames))  # disjoint
        assert len(shares[0]) == total // num_replicas
    else:  # all frames; the padding repeats fewer than num_replicas batches
        frames = [tuple(b) for s in shares for b in s]
        assert {i for b in frames for i in b} == set(range(len(COUNTS)))
        assert len(frames) - len(set(frames)) == -total % num_replicas < num_replicas
        assert len(shares[0]) == -(-total // num_replicas)
    single = ViewCountBatchSampler(batch_size=2, drop_last=drop_last, view_counts=COUNTS, shuffle=True, seed=1)
    assert shares[0][0] == single.rank_batches(3)[0] and shares[1][0] == single.rank_batches(3)[1]


def test_an_injected_distributed_sampler_gives_rank_and_process_count():
    dist = DistributedSampler(range(len(COUNTS)), num_replicas=4, rank=3, shuffle=False)
    sampler = ViewCountBatchSampler(dist, batch_size=2, view_counts=COUNTS)
    assert (sampler.num_replicas, sampler.rank) == (4, 3)
    dist.set_epoch(7)
    assert sampler.epoch == 7


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="rank"):
        ViewCountBatchSampler(view_counts=COUNTS, num_replicas=2, rank=2)
    with pytest.raises(ValueError, match="batch_size"):
        ViewCountBatchSampler(view_counts=COUNTS, batch_size=0)
    with pytest.raises(ValueError, match="view_counts"):
        ViewCountBatchSampler(view_counts=[])
