"""The dataset's splits, with training batches that mix many episodes.

A Parquet row group holds 32 consecutive frames of one episode, and
``data.dataset.RowGroupShuffleSampler`` keeps a group's rows together, so a
batch of 32 is one episode: one scene, the same few objects, and batch norm
statistics of that scene alone. Trained that way the segmenter learned no
object category in two epochs. :class:`WindowShuffleSampler` shuffles the rows
of a window of random row groups together instead; the dataset caches the
window's groups, so each group is still decoded once per epoch.
"""

from __future__ import annotations

import numpy as np
from torch.utils.data import DataLoader, Sampler

from data.dataset import TransitionDataModule, TransitionDataset, batch_loader


class WindowShuffleSampler(Sampler[int]):
    """Row groups in random order, taken ``window`` at a time; the rows of a window shuffled together.

    The order depends on the seed and the epoch only (``set_epoch``, as Lightning calls it),
    so a resumed run sees the same batches.
    """

    def __init__(self, dataset: TransitionDataset, window: int, seed: int = 0):
        self.dataset = dataset
        self.window = window
        self.seed = seed
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return len(self.dataset)

    def __iter__(self):
        rng = np.random.default_rng([self.seed, self.epoch])
        groups = self.dataset.index[:, 0] * 1_000_000 + self.dataset.index[:, 1]
        keys = rng.permutation(np.unique(groups))
        order = []
        for start in range(0, len(keys), self.window):
            rows = np.flatnonzero(np.isin(groups, keys[start : start + self.window]))
            order += rng.permutation(rows).tolist()
        return iter(order)


class SegmentationData(TransitionDataModule):
    """train / val / test of a dataset; training batches drawn from ``window`` row groups at a time."""

    def __init__(self, root, batch_size: int, num_workers: int, max_objects: int, seed: int, window: int):
        super().__init__(root, batch_size, num_workers, max_objects, seed)
        self.window = window

    def setup(self, stage: str | None = None) -> None:
        for split in ("train", "val", "test"):
            if split not in self.datasets:
                self.datasets[split] = TransitionDataset(self.root, split, self.max_objects, cache_groups=self.window)

    def train_dataloader(self) -> DataLoader:
        ds = self.datasets["train"]
        sampler = WindowShuffleSampler(ds, self.window, self.seed)
        return batch_loader(ds, self.batch_size, self.num_workers, sampler, persistent_workers=True)
