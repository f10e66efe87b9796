"""Torch access to a collected dataset: a map-style Dataset, a shuffle that
respects row groups, and a Lightning DataModule over the dataset's splits.

Samples are decoded one Parquet row group at a time (32 rows) and the last
few groups are cached per worker, so :class:`RowGroupShuffleSampler`, which
visits groups in random order and rows in random order within a group, reads
each group once per epoch instead of once per sample.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from pathlib import Path

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Sampler

from data.errors import ShardError
from data.parquet_io import ParquetShard

MANIFEST = "manifest.json"


def dataset_shards(root: str | Path) -> list[Path]:
    """The Parquet shards a finished dataset's manifest lists."""
    root = Path(root)
    manifest = root / MANIFEST
    if not manifest.exists():
        raise FileNotFoundError(
            f"{root} is not a finished dataset (no {MANIFEST}); finish it by rerunning the collect command "
            "that made it, or point at a directory made by `python -m collect`"
        )
    info = json.loads(manifest.read_text())
    paths = [root / s["files"]["parquet"]["path"] for s in info["shards"] if "parquet" in s["files"]]
    if not paths:
        raise FileNotFoundError(f"{root} has no Parquet shards (collected with format=mcap); convert with data.convert")
    return paths


def record_to_sample(record: dict, max_objects: int) -> dict:
    """A record (numpy) as tensors, objects padded to ``max_objects`` with a mask."""
    n = len(record["object_id"])
    if n > max_objects:
        raise ValueError(f"episode {record['episode_id']} has {n} objects; raise max_objects (now {max_objects})")

    def pad(x, dtype):
        x = np.asarray(x)
        out = np.zeros((max_objects, *x.shape[1:]), dtype=dtype)
        out[:n] = x
        return torch.from_numpy(out)

    pushed = record["pushed_object"]
    pushed_index = int(np.flatnonzero(record["object_id"] == pushed)[0]) if pushed >= 0 else -1
    mask = np.zeros(max_objects, dtype=bool)
    mask[:n] = True
    return {
        "rgb": torch.from_numpy(np.ascontiguousarray(record["rgb"].transpose(2, 0, 1))),  # uint8 3xHxW
        "depth": torch.from_numpy(np.array(record["depth"]))[None],  # float32 1xHxW, metres
        "segmentation": torch.from_numpy(record["segmentation"].astype(np.int64)),  # HxW object ids
        "action": torch.tensor(record["action"], dtype=torch.int64),
        "success": torch.tensor(record["success"]),
        "pushed_index": torch.tensor(pushed_index),  # row of the pushed object, -1 if none
        "agent_before": torch.from_numpy(record["agent_before"]),
        "agent_after": torch.from_numpy(record["agent_after"]),
        "camera_before": torch.from_numpy(record["camera_before"]),
        "camera_after": torch.from_numpy(record["camera_after"]),
        "intrinsics": torch.from_numpy(record["intrinsics"]),
        "object_mask": torch.from_numpy(mask),
        "object_id": pad(record["object_id"], np.int64),
        "object_category": pad(record["object_category"], np.int64),
        "object_variant": pad(record["object_variant"], np.int64),
        "object_mass": pad(record["object_mass"], np.float32),
        "pose_before": pad(record["pose_before"], np.float64),
        "pose_after": pad(record["pose_after"], np.float64),
        "visible_before": pad(record["visible_before"], bool),
        "visible_after": pad(record["visible_after"], bool),
        "step": torch.tensor(record["step"]),
        "last_step": torch.tensor(record["last_step"]),
        "episode_id": record["episode_id"],
        "scene": record["scene"],
    }


class TransitionDataset(Dataset):
    """Transitions of a finished dataset, optionally of one split."""

    def __init__(self, root: str | Path, split: str | None = None, max_objects: int = 16, cache_groups: int = 4):
        self.root = Path(root)
        self.split = split
        self.max_objects = max_objects
        self.paths = dataset_shards(self.root)
        self._shards: dict[int, ParquetShard] = {}
        self._cache: OrderedDict = OrderedDict()
        self._cache_groups = cache_groups
        index = []  # (shard, row group, row in group)
        for s in range(len(self.paths)):
            shard = self._shard(s)
            if split is None:
                keep = np.ones(shard.num_rows, dtype=bool)
            else:
                keep = (
                    np.asarray(shard.read_table(columns=["split"]).column("split").to_numpy(zero_copy_only=False))
                    == split
                )
            start = 0
            for g, size in enumerate(shard.row_group_sizes):
                rows = np.flatnonzero(keep[start : start + size])
                index += [(s, g, int(r)) for r in rows]
                start += size
        self.index = np.array(index, dtype=np.int64).reshape(-1, 3)

    def _shard(self, s: int) -> ParquetShard:
        if s not in self._shards:
            self._shards[s] = ParquetShard(self.paths[s])
        return self._shards[s]

    def _group(self, s: int, g: int) -> list[dict]:
        key = (s, g)
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        records = self._shard(s).read_row_group(g)
        self._cache[key] = records
        if len(self._cache) > self._cache_groups:
            self._cache.popitem(last=False)
        return records

    def __len__(self) -> int:
        return len(self.index)

    def record(self, i: int) -> dict:
        """The raw record (numpy arrays) of sample ``i``."""
        s, g, r = self.index[i]
        return self._group(int(s), int(g))[int(r)]

    def __getitem__(self, i: int) -> dict:
        return record_to_sample(self.record(i), self.max_objects)

    def __getstate__(self):
        # workers open their own files and caches
        state = self.__dict__.copy()
        state["_shards"], state["_cache"] = {}, OrderedDict()
        return state


class RowGroupShuffleSampler(Sampler[int]):
    """Random order that keeps the rows of one row group together.

    Groups come in random order; rows within a group are shuffled. Call
    ``set_epoch`` (the DataModule's loaders do through Lightning) for a new order.
    """

    def __init__(self, dataset: TransitionDataset, seed: int = 0):
        self.dataset = dataset
        self.seed = seed
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return len(self.dataset)

    def __iter__(self):
        rng = np.random.default_rng([self.seed, self.epoch])
        groups = self.dataset.index[:, 0] * 1_000_000 + self.dataset.index[:, 1]
        order = []
        for key in rng.permutation(np.unique(groups)):
            rows = np.flatnonzero(groups == key)
            order += rng.permutation(rows).tolist()
        self.epoch += 1
        return iter(order)


class TransitionDataModule(L.LightningDataModule):
    """train / val / test loaders from a dataset's scene splits."""

    def __init__(
        self, root: str | Path, batch_size: int = 32, num_workers: int = 2, max_objects: int = 16, seed: int = 0
    ):
        super().__init__()
        self.root = Path(root)
        self.batch_size = batch_size
        self.num_workers = num_workers
        self.max_objects = max_objects
        self.seed = seed
        self.datasets: dict[str, TransitionDataset] = {}

    def setup(self, stage: str | None = None) -> None:
        for split in ("train", "val", "test"):
            if split not in self.datasets:
                self.datasets[split] = TransitionDataset(self.root, split, self.max_objects)

    def _loader(self, split: str, shuffle: bool) -> DataLoader:
        ds = self.datasets[split]
        if not len(ds):
            raise ShardError(self.root, f"the dataset has no {split} transitions", "collect scenes of that split")
        return DataLoader(
            ds,
            batch_size=self.batch_size,
            sampler=RowGroupShuffleSampler(ds, self.seed) if shuffle else None,
            num_workers=self.num_workers,
            persistent_workers=self.num_workers > 0,
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", shuffle=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", shuffle=False)
