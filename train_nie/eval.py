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

``segmenter=FILE`` scores the same engine on keypoints from a learned
segmenter's masks as well (``eval_<split>_learned_seg.*``), and
``rollout_steps=K`` the open-loop error over k = 1..K steps
(``eval_<split>_rollout.*``, :mod:`train_nie.open_loop`).
"""

from __future__ import annotations

import csv
from pathlib import Path

import torch

from cli import checks, hydra_command
from data.atomic import write_text_atomic
from data.dataset import TransitionDataset, batch_loader
from nie_models.keypoints import extract_keypoints, keypoints_from_categories
from nie_models.nie import nie_loss
from nie_models.segmenter import Segmenter, load_segmenter, predict_categories
from sim.catalog import CATEGORIES
from train_nie import open_loop
from train_nie.config import EvalNIEConfig  # (registers the schema conf/eval_nie.yaml composes)
from train_nie.module import NAV_ACTIONS, PUSH_ACTIONS, NIEPretraining
from train_nie.plots import rollout_plot

PREDICTORS = ("nie", "static", "egomotion")
GROUPS = {"all": tuple(range(10)), "navigation": NAV_ACTIONS, "push": PUSH_ACTIONS}


def load_module(path: str | Path) -> NIEPretraining:
    path = Path(path)
    if path.suffix == ".ckpt":
        return NIEPretraining.load_from_checkpoint(path, map_location="cpu")
    return NIEPretraining.from_export(path)


@torch.no_grad()
def evaluate(
    module: NIEPretraining,
    dataset: TransitionDataset,
    batch_size: int = 64,
    num_workers: int = 2,
    segmenter: Segmenter | None = None,
) -> dict:
    """{group: {predictor: mean L1 per coordinate}, plus 'slots' and 'transitions' counts}.

    With ``segmenter`` the keypoints come from its masks; the targets still follow the
    objects really at those pixels. 'detection' then counts the simulator's observed
    slots the segmenter also found, missed, and the slots it made up.
    """
    module.eval()
    groups = [*GROUPS, *(f"{g}, found" for g in GROUPS)] if segmenter is not None else list(GROUPS)
    sums = {(g, p): 0.0 for g in groups for p in PREDICTORS}
    counts = {g: 0 for g in groups}
    transitions = {g: 0 for g in groups}
    detection = {"found": 0, "missed": 0, "made_up": 0}
    for batch in batch_loader(dataset, batch_size, num_workers):
        kp, masks = None, {}
        if segmenter is not None:
            kp = keypoints_from_categories(batch, predict_categories(segmenter, batch["rgb"], batch["depth"]))
            truth = extract_keypoints(batch)["mask"]
            detection["found"] += int((truth & kp["mask"]).sum())
            detection["missed"] += int((truth & ~kp["mask"]).sum())
            detection["made_up"] += int((~truth & kp["mask"]).sum())
            masks = {f"{g}, found": (actions, kp["mask"] & truth) for g, actions in GROUPS.items()}
        prep = module.prepare(batch, kp)
        predicted, _ = module(batch, prep)
        preds = {
            "nie": predicted,
            "static": prep["keypoints"][:, :, None].expand_as(predicted),
            "egomotion": prep["egomotion"][:, :, None].expand_as(predicted),
        }
        selections = {g: (torch.isin(prep["action"], torch.tensor(a)), prep["mask"]) for g, a in GROUPS.items()}
        selections |= {g: (torch.isin(prep["action"], torch.tensor(a)), m) for g, (a, m) in masks.items()}
        pushes = selections["push"][0]
        pushed = prep["pushed_category"][pushes]
        for c in pushed[pushed >= 0].unique().tolist():  # pushes that moved an object, by its category
            selections[f"push: {CATEGORIES[c]}"] = (pushes & (prep["pushed_category"] == c), prep["mask"])
        for g, (sel, mask) in selections.items():
            if g not in counts:
                counts[g], transitions[g] = 0, 0
                sums |= {(g, p): 0.0 for p in PREDICTORS}
            for name, pred in preds.items():
                value, n = nie_loss(pred, prep["target"], mask, prep["action"], prep["pushed_category"], sel)
                sums[(g, name)] += float(value) * int(n)
            counts[g] += int(n)
            transitions[g] += int(sel.sum())
    table = {}
    by_category = sorted(g for g in counts if g.startswith("push: "))
    for g in [*groups, *by_category]:
        n = max(counts[g], 1)
        table[g] = {p: sums[(g, p)] / n for p in PREDICTORS} | {"slots": counts[g], "transitions": transitions[g]}
    if segmenter is not None:
        table["detection"] = detection
    return table


def markdown(table: dict, split: str, masks: str = "the simulator's masks") -> str:
    lines = [
        f"Keypoint L1 error (m, mean absolute error per coordinate) on the {split} split, keypoints from {masks}",
        "",
        "| actions | transitions | object slots | NIE | static | ego-motion only |",
        "|---|---|---|---|---|---|",
    ]
    for g in (g for g in table if g != "detection"):
        row = table[g]
        lines.append(
            f"| {g} | {row['transitions']} | {row['slots']} "
            f"| {row['nie']:.4f} | {row['static']:.4f} | {row['egomotion']:.4f} |"
        )
    if "detection" in table:
        d = table["detection"]
        lines += [
            "",
            f"Category slots observed in the simulator's masks: {d['found'] + d['missed']}; the segmenter found "
            f"{d['found']}, missed {d['missed']} and made up {d['made_up']} more. Errors are over the slots it",
            "found or made up (for a push, the pushed object's category only); a made-up slot's target is its",
            "point held still in the world. Rows '..., found': only the slots the simulator's masks also have.",
        ]
    return "\n".join(lines) + "\n"


def evaluate_splits(cfg: EvalNIEConfig | dict) -> None:
    """Write ``eval_<split>.md`` and ``.csv`` for each of the config's splits; with a segmenter
    ``eval_<split>_learned_seg.*`` too, and with rollout_steps ``eval_<split>_rollout.*``."""
    cfg = checks.typed(EvalNIEConfig, cfg, "train_nie.eval")  # ranges: checked there
    module = load_module(cfg.checkpoint)
    segmenter = load_segmenter(cfg.segmenter)[0] if cfg.segmenter else None
    out = Path(cfg.out or Path(cfg.checkpoint).parent)
    for split in cfg.splits:
        ds = TransitionDataset(cfg.data, split, cfg.max_objects)
        if not len(ds):
            print(f"{cfg.data}: no {split} transitions, skipped")
            continue
        runs = [("", None, "the simulator's masks")]
        if segmenter is not None:
            runs.append(("_learned_seg", segmenter, f"the learned segmenter's masks ({cfg.segmenter})"))
        for suffix, seg, masks in runs:
            table = evaluate(module, ds, cfg.batch_size, cfg.num_workers, seg)
            text = markdown(table, split, masks)
            print(text)
            out.mkdir(parents=True, exist_ok=True)
            write_text_atomic(out / f"eval_{split}{suffix}.md", text)
            with open(out / f"eval_{split}{suffix}.csv", "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(["actions", "transitions", "slots", *PREDICTORS])
                for g in (g for g in table if g != "detection"):
                    row = table[g]
                    w.writerow([g, row["transitions"], row["slots"], *(f"{row[p]:.6f}" for p in PREDICTORS)])
        if cfg.rollout_steps:
            write_rollout(module, ds, cfg.rollout_steps, cfg.batch_size, out, split)


def write_rollout(module: NIEPretraining, ds: TransitionDataset, steps: int, batch_size: int, out: Path, split: str):
    """``eval_<split>_rollout.md``, ``.csv`` and ``.png``: the error against k (train_nie.open_loop)."""
    table = open_loop.rollout_errors(module, ds, steps, batch_size)
    text = open_loop.markdown(table, split)
    print(text)
    write_text_atomic(out / f"eval_{split}_rollout.md", text)
    with open(out / f"eval_{split}_rollout.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["k", *open_loop.PREDICTORS])
        w.writerows([k, *(f"{table[k][p]:.6f}" for p in open_loop.PREDICTORS)] for k in range(1, steps + 1))
    rollout_plot(table, out / f"eval_{split}_rollout.png", f"{split}: open-loop keypoint error")


main = hydra_command("eval_nie", evaluate_splits, typed=True)

if __name__ == "__main__":
    main()
