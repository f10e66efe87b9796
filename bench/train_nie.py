"""NIE training throughput: reading real shards against the same batches in memory.

    python bench/train_nie.py [DATASET] [--batches 40] [--batch-size 64]

Collects a small 64 px dataset first when DATASET is not given. In one run:
samples/s of the training step (keypoints, forward, backward, Adam) fed by
the DataModule's loader (``--workers``, row-group shuffle) and fed the same
batches from memory, the share of throughput that loading costs, and the
time of keypoint/target extraction within a step (computed on the fly, not
stored in the shards). Target: loading costs <= 10 %.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
import time
from pathlib import Path

# Run as a script, this file's folder comes first on sys.path and its name
# would shadow the `train_nie` package; take the folder out.
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import torch  # noqa: E402

from collect.config import collect_config  # noqa: E402
from collect.run import collect  # noqa: E402
from data.dataset import TransitionDataModule  # noqa: E402
from train_nie.module import NIEPretraining  # noqa: E402


def step(model, opt, batch) -> None:
    loss, _ = model._losses(batch, references=False)["loss"]
    opt.zero_grad()
    loss.backward()
    opt.step()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset", nargs="?")
    parser.add_argument("--batches", type=int, default=40)
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--workers", type=int, default=0, help="DataLoader workers (train_nie's default: 0)")
    args = parser.parse_args()
    tmp = tempfile.TemporaryDirectory()
    root = Path(args.dataset) if args.dataset else Path(tmp.name) / "ds"
    if not args.dataset:
        cfg = collect_config(
            ["scenes=kitchens", "episodes_per_scene=4", "format=parquet", "progress=false", f"out={root}"]
        )
        with contextlib.redirect_stdout(io.StringIO()):
            collect(cfg)
    dm = TransitionDataModule(root, batch_size=args.batch_size, num_workers=args.workers)
    dm.setup()
    res = dm.datasets["train"][0]["rgb"].shape[-1]
    torch.manual_seed(0)
    model = NIEPretraining(res, {})
    opt = torch.optim.Adam(model.parameters(), 1e-3)
    loader = dm.train_dataloader()
    batches, it = [], iter(loader)
    for _ in range(args.batches):  # warm-up epoch slice; these batches are also the in-memory set
        try:
            batches.append(next(it))
        except StopIteration:
            it = iter(loader)
            batches.append(next(it))
    for b in batches[:3]:
        step(model, opt, b)
    # 1) from memory
    t = time.perf_counter()
    for b in batches:
        step(model, opt, b)
    memory = len(batches) * args.batch_size / (time.perf_counter() - t)
    # 2) from the shards through the loader
    n, t, it = 0, time.perf_counter(), iter(loader)
    while n < len(batches):
        try:
            b = next(it)
        except StopIteration:
            it = iter(loader)
            continue
        step(model, opt, b)
        n += 1
    shards = n * args.batch_size / (time.perf_counter() - t)
    # 3) keypoint extraction alone
    t = time.perf_counter()
    with torch.no_grad():
        for b in batches:
            model.prepare(b)
    prep_ms = (time.perf_counter() - t) / len(batches) * 1000
    print(
        f"dataset {root} ({res} px), batch {args.batch_size}, {len(batches)} batches, "
        f"torch threads {torch.get_num_threads()}"
    )
    print(f"training samples/s from memory: {memory:.0f}")
    print(f"training samples/s from shards: {shards:.0f} ({args.workers} DataLoader workers)")
    print(f"loading costs {100 * (1 - shards / memory):.1f} % of throughput")
    step_ms = args.batch_size / memory * 1000
    print(f"keypoints + targets: {prep_ms:.1f} ms of a {step_ms:.0f} ms step ({100 * prep_ms / step_ms:.0f} %)")


if __name__ == "__main__":
    main()
