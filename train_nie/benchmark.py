"""``python -m train_nie.benchmark data=DIR``: the dynamics leaderboard, trained and scored on one dataset.

Each model of the leaderboard (``train_nie.config.DynamicsBenchmarkConfig.models``) is trained by ``python -m
train_nie`` (one recipe for all, in ``runs/dynamics/<dataset>/<model>``) and
scored on the dataset's val split (unseen scenes, the seen variants 1-4) and
test split (unseen scenes, the unseen variant 5), beside the static and
ego-motion-only predictors on the same transitions:

- one-step keypoint L1 (m, mean absolute error per coordinate) overall, per
  action group and, for pushes, per pushed category (``train_nie.eval``);
- the pushed object's pose error in cm and degrees (``train_nie.pose_error``);
- open-loop keypoint L1 over k = 1..5 consecutive steps (``train_nie.open_loop``).

Each model leaves one record, ``results/dynamics_<dataset>/<model>.json`` (its
training overrides, the code version, the dataset's fingerprint, every
figure); the tables and the plot (``train_nie.leaderboard``) come from the
records alone. It resumes: a model with a record is skipped, a trained one is
only scored, and a killed training resumes from its last checkpoint.
``only=[nie,rigid]`` runs a part; ``report_only=true`` rebuilds the tables.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import torch

from cli import UsageError, checks, code_version, hydra_command, python_m
from cli.platform_info import platform_info
from data.atomic import finite_or_none, write_json_atomic
from data.dataset import TransitionDataset, batch_loader
from data.readers import load_manifest
from sim.catalog import CATEGORIES
from train_nie import leaderboard, open_loop
from train_nie.config import DynamicsBenchmarkConfig  # (registers the schema conf/dynamics_benchmark.yaml composes)
from train_nie.eval import evaluate, load_module
from train_nie.module import NIEPretraining
from train_nie.pose_error import pose_errors

REFERENCES = ("static", "egomotion")


@torch.no_grad()
def push_pose_table(module: NIEPretraining, dataset: TransitionDataset, batch_size: int = 64) -> dict:
    """{"all": {predictor: {...}}, "by_category": {name: {...}}}: pose errors of the pushed objects.

    Each entry: mean and median cm, mean and median degrees, and how many
    pushes count for each (rotations: those whose keypoints fix one).
    """
    module.eval()
    errors = {p: {"cm": [], "deg": []} for p in ("model", *REFERENCES)}
    categories = []
    for batch in batch_loader(dataset, batch_size):
        prep = module.prepare(batch)
        predicted, _ = module(batch, prep)
        slot = prep["pushed_category"]
        rows = torch.nonzero(slot >= 0)[:, 0]
        rows = rows[prep["mask"][rows, slot[rows]]]  # the pushed object was seen before the push
        if not len(rows):
            continue
        s, a = slot[rows], prep["action"][rows]
        before = prep["keypoints"][rows, s]
        truth = prep["target"][rows, s]
        candidates = {"model": predicted[rows, s, a], "static": before, "egomotion": prep["egomotion"][rows, s]}
        for name, pred in candidates.items():
            for unit, values in pose_errors(before, pred, truth).items():
                errors[name][unit].append(values)
        categories.append(s)
    if not categories:
        return {"all": {}, "by_category": {}}
    cats = torch.cat(categories)
    flat = {p: {u: torch.cat(v) for u, v in units.items()} for p, units in errors.items()}

    def summary(select: torch.Tensor) -> dict:
        out = {}
        for name, units in flat.items():
            cm, deg = units["cm"][select], units["deg"][select]
            deg = deg[~deg.isnan()]
            out[name] = {
                "cm": float(cm.mean()),
                "cm_median": float(cm.median()),
                "deg": float(deg.mean()) if len(deg) else math.nan,
                "deg_median": float(deg.median()) if len(deg) else math.nan,
                "pushes": int(select.sum()),
                "rotations": len(deg),
            }
        return out

    everything = torch.ones_like(cats, dtype=torch.bool)
    by_category = {CATEGORIES[c]: summary(cats == c) for c in sorted(cats.unique().tolist())}
    return {"all": summary(everything), "by_category": by_category}


def _renamed(table: dict) -> dict:
    """train_nie.eval's rows with its "nie" column called "model"."""
    return {g: {("model" if k == "nie" else k): v for k, v in row.items()} for g, row in table.items()}


def score(module: NIEPretraining, cfg: DynamicsBenchmarkConfig) -> dict:
    """Every figure of one model on each of the benchmark's splits."""
    splits = {}
    for split in cfg.splits:
        ds = TransitionDataset(cfg.data, split, cfg.max_objects)
        if not len(ds):
            raise UsageError(f"{cfg.data} has no {split} transitions; collect scenes of every split")
        print(f"  {split}: {len(ds)} transitions", flush=True)
        rollout = open_loop.rollout_errors(module, ds, cfg.rollout_steps, cfg.batch_size)
        splits[split] = {
            "transitions": len(ds),
            "one_step": _renamed(evaluate(module, ds, cfg.batch_size, cfg.num_workers)),
            "pose": push_pose_table(module, ds, cfg.batch_size),
            "rollout": {
                "windows": rollout["windows"],
                "slots": rollout["slots"],
                "k": {str(k): _renamed({0: rollout[k]})[0] for k in range(1, cfg.rollout_steps + 1)},
            },
        }
    return splits


def train(cfg: DynamicsBenchmarkConfig, name: str, folder: Path) -> float:
    """``python -m train_nie`` for one model (it resumes by itself); returns its seconds."""
    args = [f"data={cfg.data}", f"out={folder}", "export=", *cfg.train, *cfg.models[name].train]
    start = time.perf_counter()
    python_m(["train_nie", *args], folder / "benchmark.log")
    return time.perf_counter() - start


def run_model(cfg: DynamicsBenchmarkConfig, name: str) -> Path:
    record = Path(cfg.out) / f"{name}.json"
    folder = Path(cfg.runs) / name
    seconds = None
    if not (folder / "nie.pt").exists():
        print(f"{name}: training in {folder}", flush=True)
        seconds = train(cfg, name, folder)
    print(f"{name}: scoring {folder / 'nie.pt'}", flush=True)
    module = load_module(folder / "nie.pt")
    entry = cfg.models[name]
    write_json_atomic(  # strict JSON: a category no test transition shows scores null, not NaN
        record,
        finite_or_none(
            {
                "model": name,
                "label": entry.label,
                "about": entry.about,
                "train_overrides": [*cfg.train, *entry.train],
                "nie_config": module.export()["nie_config"],
                "parameters": sum(p.numel() for p in module.parameters()),
                "train_seconds": seconds,  # of the call that trained it (a resumed run: its last part); None: earlier
                "dataset": str(cfg.data),
                "platform": platform_info(),
                "dataset_fingerprint": load_manifest(cfg.data)["fingerprint"],
                "code_version": code_version(),
                "command": f"python -m train_nie.benchmark data={cfg.data} only=[{name}]",
                "splits": score(module, cfg),
            }
        ),
    )
    return record


def run_benchmark(cfg: DynamicsBenchmarkConfig | dict) -> list[Path]:
    """The leaderboard's models as ``cfg`` says (its dataclass, or its dict: a test's); returns the records."""
    cfg = checks.typed(DynamicsBenchmarkConfig, cfg, "train_nie.benchmark")  # `only`, ranges: checked there
    models = cfg.only or list(cfg.models)
    out = Path(cfg.out)
    if not cfg.report_only:
        load_manifest(cfg.data)  # a clear error if DIR is not a finished dataset
        for name in models:
            if (out / f"{name}.json").exists():
                print(f"{name}: recorded in {out / f'{name}.json'}, skipped")
                continue
            print(f"wrote {run_model(cfg, name)}", flush=True)
    text = leaderboard.write_report(out)
    print(text)
    return sorted(out.glob("*.json"))


main = hydra_command("dynamics_benchmark", run_benchmark, typed=True)

if __name__ == "__main__":
    main()
