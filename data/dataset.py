"""Torch access to a collected dataset: a map-style Dataset, a shuffle that
respects row groups, and a Lightning DataModule over the dataset's splits.

Samples are decoded one Parquet row group at a time (32 rows) and the last
few groups are cached per worker, so :class:`RowGroupShuffleSampler`, which
visits groups in random order and rows in random order within a group, reads
each group once per epoch instead of once per sample.
"""

from __future__ import annotations

from collections import OrderedDict
from pathlib import Path

import lightning as L
import numpy as np
import torch
from torch.utils.data import BatchSampler, DataLoader, Dataset, Sampler, SequentialSampler, get_worker_info

from cli import UsageError
from data.errors import ShardError
from data.parquet_io import ParquetShard, flat_values
from data.readers import shard_files
from data.schema import BY_NAME


def record_to_sample(record: dict, max_objects: int) -> dict:
    """A record (numpy) as tensors, objects padded to ``max_objects`` with a mask."""
    n = len(record["object_id"])
    if n > max_objects:
        raise UsageError(f"episode {record['episode_id']} has {n} objects; raise max_objects (now {max_objects})")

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
        "segmentation": torch.from_numpy(record["segmentation"].astype(np.int16)),  # HxW object ids (<= max_objects)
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


def group_arrays(shard: ParquetShard, g: int, max_objects: int) -> dict:
    """One row group as numpy arrays shaped like a batch of ``record_to_sample`` outputs.

    Vectorised over the group's rows (images joined and reshaped in one go,
    objects padded by index arithmetic): decoding costs a fraction of doing
    it sample by sample, which matters on a 2-core machine.
    """
    # in a DataLoader worker, the other workers have the other cores: decode on this one only
    table = shard.read_table(g, use_threads=get_worker_info() is None)
    n, h, w = table.num_rows, shard.height, shard.width

    def col(name):
        return table.column(name).combine_chunks()

    def images(name):
        shape = (n, h, w, 3) if name == "rgb" else (n, h, w)
        return flat_values(col(name)).reshape(shape)

    def padded(name, dtype):
        c = col(name)
        offsets = c.offsets.to_numpy()
        counts = np.diff(offsets)
        if counts.max(initial=0) > max_objects:
            raise UsageError(f"{shard.path}: {counts.max()} objects in a transition; raise max_objects ({max_objects})")
        tail = BY_NAME[name].shape[1:]
        values = flat_values(c).reshape(-1, *tail)
        out = np.zeros((n, max_objects, *tail), dtype=dtype)
        rows = np.repeat(np.arange(n), counts)
        slots = np.arange(len(values)) - np.repeat(offsets[:-1], counts)
        out[rows, slots] = values
        return out, rows, slots

    object_id, rows, slots = padded("object_id", np.int64)
    mask = np.zeros((n, max_objects), dtype=bool)
    mask[rows, slots] = True
    pushed = col("pushed_object").to_numpy().astype(np.int64)
    hit = (object_id == pushed[:, None]) & mask & (pushed[:, None] >= 0)
    pushed_index = np.where(hit.any(1), hit.argmax(1), -1)
    out = {
        "rgb": np.ascontiguousarray(images("rgb").transpose(0, 3, 1, 2)),  # once per group, not per batch
        "depth": images("depth")[:, None],
        "segmentation": images("segmentation").astype(np.int16),  # ids <= max_objects: a quarter of int64 to ship
        "action": col("action").to_numpy().astype(np.int64),
        "success": col("success").to_numpy(zero_copy_only=False),
        "pushed_index": pushed_index,
        "object_mask": mask,
        "object_id": object_id,
        "step": col("step").to_numpy().astype(np.int64),
        "last_step": col("last_step").to_numpy(zero_copy_only=False),
        "episode_id": np.array(col("episode_id").to_pylist(), dtype=object),
        "scene": np.array(col("scene").to_pylist(), dtype=object),
    }
    for name in ("agent_before", "agent_after", "camera_before", "camera_after", "intrinsics"):
        out[name] = flat_values(col(name)).reshape(n, *BY_NAME[name].shape)
    for name, dtype in (
        ("object_category", np.int64),
        ("object_variant", np.int64),
        ("object_mass", np.float32),
        ("pose_before", np.float64),
        ("pose_after", np.float64),
        ("visible_before", bool),
        ("visible_after", bool),
    ):
        out[name] = padded(name, dtype)[0]
    return out


class EpochBatchSampler(BatchSampler):
    """Batches of a sampler, in an order that suits ``workers`` DataLoader workers.

    A DataLoader hands batch j to worker j % workers. Consecutive batches share
    row groups (a batch may end inside one), so dealt out round-robin every
    worker would decode most groups. Instead the epoch's batches are cut into
    ``workers`` runs and interleaved: each worker gets one run, in order, and
    decodes each of its groups once. Lightning's ``set_epoch`` is passed on to
    the sampler, so a resumed run sees the same shuffle as an uninterrupted one.
    """

    def __init__(self, sampler, batch_size: int, drop_last: bool = False, workers: int = 0):
        super().__init__(sampler, batch_size, drop_last)
        self.workers = workers

    def set_epoch(self, epoch: int) -> None:
        if hasattr(self.sampler, "set_epoch"):
            self.sampler.set_epoch(epoch)

    def __iter__(self):
        batches = list(super().__iter__())
        if self.workers < 2:
            return iter(batches)
        runs = np.array_split(np.arange(len(batches)), self.workers)
        order = [run[i] for i in range(len(runs[0])) for run in runs if i < len(run)]
        return iter([batches[k] for k in order])


IMAGES = ("rgb", "depth", "segmentation")


def _small_as_numpy(batch: dict) -> dict:
    return {k: v if k in IMAGES or not torch.is_tensor(v) else v.numpy() for k, v in batch.items()}


class BatchLoader(DataLoader):
    """A DataLoader whose workers send the images of a batch as tensors (in
    shared memory, not copied) and its ~20 small arrays as numpy, in the one
    pickle of the batch; the main process wraps those as tensors (no copy).

    torch's default sends every tensor through a shared-memory file of its own,
    which at about 1 ms each capped loading at about 1,400 rows/s at 64 px on
    2 cores, below what two workers decode; sending everything through the
    pipe instead copies megabytes per batch at 224 px.
    """

    def __iter__(self):
        for batch in super().__iter__():
            yield {k: torch.from_numpy(v) if isinstance(v, np.ndarray) else v for k, v in batch.items()}


def batch_loader(
    dataset: TransitionDataset, batch_size: int, num_workers: int = 0, sampler=None, persistent_workers: bool = False
) -> DataLoader:
    """A DataLoader that fetches whole batches from the dataset (one call per batch)."""
    sampler = sampler if sampler is not None else SequentialSampler(dataset)
    batches = EpochBatchSampler(sampler, batch_size, drop_last=False, workers=num_workers)
    return BatchLoader(
        dataset,
        batch_size=None,
        sampler=batches,
        collate_fn=_small_as_numpy,
        num_workers=num_workers,
        persistent_workers=persistent_workers and num_workers > 0,
    )


class TransitionDataset(Dataset):
    """Transitions of a finished dataset, optionally of one split."""

    def __init__(self, root: str | Path, split: str | None = None, max_objects: int = 16, cache_groups: int = 4):
        self.root = Path(root)
        self.split = split
        self.max_objects = max_objects
        self.paths = shard_files(self.root, "parquet")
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

    def _group(self, s: int, g: int) -> dict:
        """A row group decoded at once into batch-shaped numpy arrays (cached)."""
        key = (s, g)
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        shard = self._shard(s)
        arrays = group_arrays(shard, g, self.max_objects)
        self._cache[key] = arrays
        if len(self._cache) > self._cache_groups:
            self._cache.popitem(last=False)
        return arrays

    def __len__(self) -> int:
        return len(self.index)

    def record(self, i: int) -> dict:
        """The raw record (numpy arrays, as data.schema) of sample ``i``."""
        s, g, r = self.index[i]
        return self._shard(int(s)).read_row_group(int(g))[int(r)]

    def __getitem__(self, i):
        """An int gives one sample; a list of ints gives a whole batch (see :func:`batch_loader`)."""
        if isinstance(i, (list, tuple, np.ndarray)):
            return self._batch([int(k) for k in i])
        batch = self._batch([int(i)])
        return {k: v[0] for k, v in batch.items()}

    def _batch(self, indices: list[int]) -> dict:
        """The samples at ``indices`` as one batch, rows gathered from cached row groups.

        Each array is written once, straight into its place in the batch: at
        224 px a batch holds 14 MB of images, and every extra copy shows.
        """
        parts: dict[tuple[int, int], tuple[list, list]] = {}  # row group -> (places in the batch, rows in it)
        for place, k in enumerate(indices):
            s, g, r = (int(v) for v in self.index[k])
            places, rows = parts.setdefault((s, g), ([], []))
            places.append(place)
            rows.append(r)
        groups = {key: self._group(*key) for key in parts}
        batch = {}
        for name, first in groups[next(iter(parts))].items():
            out = np.empty((len(indices), *first.shape[1:]), dtype=first.dtype)
            for key, (places, rows) in parts.items():
                out[places] = groups[key][name][rows]
            batch[name] = out.tolist() if out.dtype == object else torch.from_numpy(out)
        return batch

    def __getstate__(self):
        # workers open their own files and caches
        state = self.__dict__.copy()
        state["_shards"], state["_cache"] = {}, OrderedDict()
        return state


class RowGroupShuffleSampler(Sampler[int]):
    """Random order that keeps the rows of ``window`` row groups together.

    Groups come in random order, ``window`` at a time; the rows of a window are
    shuffled together (window 1: each group's rows stay together, so each group
    is decoded once; train_seg mixes 8 groups, as one group is one episode). The
    order is a function of the seed and the epoch only (a DataLoader with
    workers asks for it twice); call ``set_epoch`` for a new one, as Lightning
    does each epoch, like torch's DistributedSampler.
    """

    def __init__(self, dataset: TransitionDataset, seed: int = 0, window: int = 1):
        self.dataset = dataset
        self.seed = seed
        self.window = window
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
        sampler = RowGroupShuffleSampler(ds, self.seed) if shuffle else None
        return batch_loader(ds, self.batch_size, self.num_workers, sampler, persistent_workers=True)

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", shuffle=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", shuffle=False)
