"""The dataset's splits, with training batches that mix many episodes.

A Parquet row group holds 32 consecutive frames of one episode, and
``data.dataset.RowGroupShuffleSampler`` keeps a group's rows together, so a
batch of 32 is one episode: one scene, the same few objects, and batch norm
statistics of that scene alone. Trained that way the segmenter learned no
object category in two epochs. Here the sampler shuffles the rows of a window
of random row groups together instead (``window``); the dataset caches the
window's groups, so each group is still decoded once per epoch.
"""

from __future__ import annotations

from torch.utils.data import DataLoader

from data.dataset import RowGroupShuffleSampler, TransitionDataModule, TransitionDataset, batch_loader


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
        sampler = RowGroupShuffleSampler(ds, self.seed, window=self.window)
        return batch_loader(ds, self.batch_size, self.num_workers, sampler, persistent_workers=True)
