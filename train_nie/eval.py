"""``python -m train_nie.eval checkpoint=FILE data=DIR``: keypoint error tables.

For each split (val: unseen scenes; test: unseen scenes and the unseen
variant 5), the keypoint L1 error in metres of the NIE and of two reference
predictors on the same transitions: "static" (keypoints unchanged) and
"ego-motion only" (objects assumed still, the true camera motion applied),
overall and per action group.

How it is averaged: over every counted (transition, object slot, keypoint,
coordinate) alike, i.e. the mean absolute error per coordinate. A slot counts
when its category was observed before the action; for a push only the pushed
object's slot counts. Multiply by 3 for the mean L1 norm per keypoint. (The
paper does not say how its 0.148 / 0.114 are averaged.)
"""

from __future__ import annotations

import csv
from pathlib import Path

import torch

import train_nie.config  # noqa: F401  (registers the schema conf/eval_nie.yaml composes)
from cli import hydra_command
from data.dataset import TransitionDataset, batch_loader
from nie_models.nie import nie_loss
from train_nie.module import NAV_ACTIONS, PUSH_ACTIONS, NIEPretraining

PREDICTORS = ("nie", "static", "egomotion")
GROUPS = {"all": tuple(range(10)), "navigation": NAV_ACTIONS, "push": PUSH_ACTIONS}


def load_module(path: str | Path) -> NIEPretraining:
    path = Path(path)
    if path.suffix == ".ckpt":
        return NIEPretraining.load_from_checkpoint(path, map_location="cpu")
    return NIEPretraining.from_export(path)


@torch.no_grad()
def evaluate(module: NIEPretraining, dataset: TransitionDataset, batch_size: int = 64, num_workers: int = 2) -> dict:
    """{group: {predictor: mean L1 per coordinate}, plus 'slots' and 'transitions' counts}."""
    module.eval()
    sums = {(g, p): 0.0 for g in GROUPS for p in PREDICTORS}
    counts = {g: 0 for g in GROUPS}
    transitions = {g: 0 for g in GROUPS}
    for batch in batch_loader(dataset, batch_size, num_workers):
        prep = module.prepare(batch)
        predicted, _ = module(batch, prep)
        preds = {
            "nie": predicted,
            "static": prep["keypoints"][:, :, None].expand_as(predicted),
            "egomotion": prep["egomotion"][:, :, None].expand_as(predicted),
        }
        for g, actions in GROUPS.items():
            sel = torch.isin(prep["action"], torch.tensor(actions))
            for name, pred in preds.items():
                value, n = nie_loss(pred, prep["target"], prep["mask"], prep["action"], prep["pushed_category"], sel)
                sums[(g, name)] += float(value) * int(n)
            counts[g] += int(n)
            transitions[g] += int(sel.sum())
    table = {}
    for g in GROUPS:
        n = max(counts[g], 1)
        table[g] = {p: sums[(g, p)] / n for p in PREDICTORS} | {"slots": counts[g], "transitions": transitions[g]}
    return table


def markdown(table: dict, split: str) -> str:
    lines = [
        f"Keypoint L1 error (m, mean absolute error per coordinate) on the {split} split",
        "",
        "| actions | transitions | object slots | NIE | static | ego-motion only |",
        "|---|---|---|---|---|---|",
    ]
    for g, row in table.items():
        lines.append(
            f"| {g} | {row['transitions']} | {row['slots']} "
            f"| {row['nie']:.4f} | {row['static']:.4f} | {row['egomotion']:.4f} |"
        )
    return "\n".join(lines) + "\n"


def evaluate_splits(cfg: dict) -> None:
    """Write ``eval_<split>.md`` and ``.csv`` for each of the config's splits."""
    module = load_module(cfg["checkpoint"])
    out = Path(cfg["out"] or Path(cfg["checkpoint"]).parent)
    for split in cfg["splits"]:
        ds = TransitionDataset(cfg["data"], split, cfg["max_objects"])
        if not len(ds):
            print(f"{cfg['data']}: no {split} transitions, skipped")
            continue
        table = evaluate(module, ds, cfg["batch_size"], cfg["num_workers"])
        text = markdown(table, split)
        print(text)
        out.mkdir(parents=True, exist_ok=True)
        (out / f"eval_{split}.md").write_text(text)
        with open(out / f"eval_{split}.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["actions", "transitions", "slots", *PREDICTORS])
            for g, row in table.items():
                w.writerow([g, row["transitions"], row["slots"], *(f"{row[p]:.6f}" for p in PREDICTORS)])


main = hydra_command("eval_nie", evaluate_splits)

if __name__ == "__main__":
    main()
