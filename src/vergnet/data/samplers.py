"""Samplers: training order and per-item seeds as pure functions of (seed, epoch, index); rank shards.

Training randomness (shuffling, augmentation, noise) must not depend on torch's global RNG, on the
number of DataLoader workers or on what ran before, or a run resumed from a checkpoint would replay
epoch 0's randomness and drift from an uninterrupted run. ``TrainSampler`` yields
``(index, item seed)`` pairs: its order is a permutation seeded by (seed, epoch), each item's seed
is ``item_seed(seed, epoch, index)``, and ``GraspDataset`` draws everything for that item from it.
Lightning calls ``set_epoch(epoch)`` on the loader's sampler before every training epoch (also
after a resume, with the restored epoch): ``fit_loop.on_advance_start`` -> ``_set_sampler_epoch``,
which looks at ``loader.sampler`` and ``loader.batch_sampler.sampler``.

Both samplers shard by rank themselves (``num_replicas`` / ``rank``, from the trainer):

- ``TrainSampler``: the permutation padded to a multiple of ``num_replicas`` (repeating its
  start, as ``DistributedSampler``; a repeated image gets a seed of its own), then every
  ``num_replicas``-th item from ``rank``: disjoint, equal-length shards.
- ``EvalSampler``: images in order, every ``num_replicas``-th from ``rank``, *not* padded, so each
  validation / test image is scored exactly once and DDP metrics equal one process's.

They subclass ``DistributedSampler`` so that Lightning leaves them in place whatever
``trainer.use_distributed_sampler`` says (it only injects a sampler when the loader's is not a
``DistributedSampler``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator

import numpy as np
from torch.utils.data.distributed import DistributedSampler


def _hash_seed(*parts) -> int:
    text = ":".join(str(int(p)) if not isinstance(p, str) else p for p in parts)
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "big") & (2**63 - 1)


def item_seed(seed: int, epoch: int, index: int, copy: int = 0) -> int:
    """The seed of training item ``index`` in ``epoch`` (``copy`` > 0: a padded repeat), in [0, 2^63)."""
    return _hash_seed("item", seed, epoch, index, copy)


def epoch_order(seed: int, epoch: int, n: int) -> np.ndarray:
    """The training order of ``n`` images in ``epoch``: a permutation seeded by (seed, epoch)."""
    return np.random.default_rng(_hash_seed("order", seed, epoch)).permutation(n)


class TrainSampler(DistributedSampler):
    """Shuffled ``(index, item seed)`` pairs of this rank's shard; ``set_epoch`` picks the epoch."""

    def __init__(self, num_items: int, seed: int, num_replicas: int = 1, rank: int = 0):
        super().__init__(
            range(num_items), num_replicas=num_replicas, rank=rank, shuffle=True, seed=int(seed)
        )
        self.num_items = num_items

    def __iter__(self) -> Iterator[tuple[int, int]]:
        order = epoch_order(self.seed, self.epoch, self.num_items)
        for position in range(self.rank, self.total_size, self.num_replicas):
            index = int(order[position % self.num_items])
            yield index, item_seed(self.seed, self.epoch, index, position // self.num_items)

    def __len__(self) -> int:
        return self.num_samples


class EvalSampler(DistributedSampler):
    """Indices ``rank, rank + num_replicas, ...``: every image once over all ranks, no padding."""

    def __init__(self, num_items: int, num_replicas: int = 1, rank: int = 0):
        super().__init__(range(num_items), num_replicas=num_replicas, rank=rank, shuffle=False)
        self.num_items = num_items
        self.indices = list(range(rank, num_items, num_replicas))

    def __iter__(self) -> Iterator[int]:
        return iter(self.indices)

    def __len__(self) -> int:
        return len(self.indices)
