"""The settings of ``python -m train_nie`` and ``python -m train_nie.eval``, each with its one default.

The YAML files in ``conf/`` compose these schemas and set nothing else; any
field is a Hydra override away (``max_epochs=2``, ``nie.use_visual=false``,
``trainer.accelerator=gpu``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from cli import UsageError, checks
from nie_models.nie import NIEConfig
from training.trainer import check_training, trainer_defaults


def _trainer_defaults() -> dict[str, Any]:
    """Passed to ``lightning.Trainer`` (training.trainer): multi-GPU and multi-node training by config alone."""
    return trainer_defaults(gradient_clip_val=1.0)


SPLITS = ("train", "val", "test")


@dataclass
class PlotsConfig:
    samples: int = 6  # test transitions drawn with true and predicted keypoints


@dataclass
class TrainNIEConfig:
    data: str = "datasets/kitchens"  # a dataset directory made by `python -m collect`
    out: str = "runs/train_nie/${basename:${data}}"
    export: str = "checkpoints/nie/pretrained.pt"  # where rl's +nie=pretrained loads the engine from
    seed: int = 0
    batch_size: int = 64
    # decode in the training process: on 2 cores, worker processes slow torch's threads more than decoding costs
    num_workers: int = 0
    max_epochs: int = 8
    max_objects: int = 16
    lr: float = 0.001
    weight_decay: float = 0.0
    resume: bool = True  # continue from out/checkpoints/last.ckpt if it is there
    torch_threads: int | None = None  # e.g. 1 when several jobs share the cores (35 min beside others, 3 alone)
    nie: NIEConfig = field(default_factory=NIEConfig)  # nie.use_visual=false: the paper's "NIE w/o VO"
    trainer: dict[str, Any] = field(default_factory=_trainer_defaults)
    plots: PlotsConfig = field(default_factory=PlotsConfig)
    force: bool = False  # write `export` over a file that is no engine of this dataset (a policy, another's)

    def __post_init__(self):
        check_training(self)
        checks.whole("plots.samples", self.plots.samples, 0)


@dataclass
class EvalNIEConfig:
    checkpoint: str = "checkpoints/nie/pretrained.pt"  # an exported nie.pt (or a Lightning .ckpt)
    data: str = "datasets/kitchens"
    splits: list[str] = field(default_factory=lambda: ["val", "test"])
    batch_size: int = 64
    num_workers: int = 2
    max_objects: int = 16
    out: Any = None  # where to write eval_<split>.md / .csv; default: beside the checkpoint
    # a segmenter (python -m train_seg): also scored with its masks in place of the simulator's,
    # written to eval_<split>_learned_seg.md / .csv
    segmenter: Any = None
    # open-loop error over k = 1..rollout_steps consecutive steps (eval_<split>_rollout.*); 0: none
    rollout_steps: int = 5

    def __post_init__(self):
        check_splits(self.splits)
        for key in ("batch_size", "max_objects"):
            checks.whole(key, getattr(self, key), 1)
        checks.whole("num_workers", self.num_workers, 0)
        checks.whole("rollout_steps", self.rollout_steps, 0, why=" (0: none)")


def check_splits(splits) -> None:
    if not splits or any(s not in SPLITS for s in splits):
        raise UsageError(f"splits={list(splits)!r}; give one or more of {', '.join(SPLITS)}")


@dataclass
class BenchmarkModel:
    """One entry of the dynamics benchmark's leaderboard (conf/dynamics_benchmark.yaml)."""

    label: str = MISSING  # its row in the tables
    about: str = MISSING  # one line: what it is
    train: list[str] = field(default_factory=list)  # the `python -m train_nie` overrides that make it


def _leaderboard() -> dict[str, BenchmarkModel]:
    """The dynamics benchmark's models: each is `python -m train_nie` with one recipe and its overrides
    (nie_models.predictors, nie_models.nie); the static and ego-motion-only predictors are scored beside each."""
    entries = {
        "nie": (
            "NIE (affine)",
            "the paper's engine, a 3x4 transform per slot and action, from image, keypoints, category and action",
            [],
        ),
        "nie_no_vo": (
            "NIE w/o VO (affine)",
            "the same without the image (the paper's ablation)",
            ["nie.use_visual=false"],
        ),
        "displacement": (
            "keypoint-displacement MLP",
            "the NIE's inputs and MLP, a displacement per keypoint out instead of a transform",
            ["nie.predictor=displacement"],
        ),
        "rigid": (
            "SE(3) pose predictor",
            "no image; an SE(3) motion about the centroid from the slot's pose, category and action",
            ["nie.predictor=rigid", "nie.use_visual=false"],
        ),
        "relational": (
            "relational (KINet-style GNN)",
            "no image; one round of messages between observed slots per action, a displacement per keypoint out",
            ["nie.predictor=relational", "nie.use_visual=false"],
        ),
        "ego_exact": (
            "NIE (ego-exact)",
            "the camera's motion computed from its pitch, not learnt (navigation exact unless a MoveAhead is "
            "refused, which it learns); the NIE's affine predictor, in the levelled frame, only for what a push "
            "adds, weighted by a learnt choice of the pushed slot",
            ["nie.ego_exact=true"],
        ),
    }
    return {name: BenchmarkModel(label, about, train) for name, (label, about, train) in entries.items()}


@dataclass
class DynamicsBenchmarkConfig:
    data: str = "datasets/bedrooms_64"  # one dataset made by `python -m collect`: its splits are the benchmark's
    out: str = "results/dynamics_${basename:${data}}"  # records (one JSON per model), README.md, plot
    runs: str = "runs/dynamics/${basename:${data}}"  # each model's training folder (checkpoints: not committed)
    models: dict[str, BenchmarkModel] = field(default_factory=_leaderboard)  # the leaderboard
    only: list[str] = field(default_factory=list)  # a part of the leaderboard (default: all of it)
    # overrides for every model's training, e.g. add max_epochs=2
    train: list[str] = field(default_factory=lambda: ["trainer.enable_progress_bar=false"])
    splits: list[str] = field(default_factory=lambda: ["val", "test"])  # val: seen variants; test: unseen
    rollout_steps: int = 5  # open-loop error over k = 1..rollout_steps
    batch_size: int = 64
    num_workers: int = 0
    max_objects: int = 16
    report_only: bool = False  # only rebuild the tables and plot from the records in `out`

    def __post_init__(self):
        check_splits(self.splits)
        if unknown := [m for m in self.only if m not in self.models]:
            raise UsageError(f"only={unknown}: not on the leaderboard; valid: {', '.join(self.models)}")
        checks.whole("rollout_steps", self.rollout_steps, 1)
        for key in ("batch_size", "max_objects"):
            checks.whole(key, getattr(self, key), 1)
        checks.whole("num_workers", self.num_workers, 0)


ConfigStore.instance().store(name="train_nie_schema", node=TrainNIEConfig)
ConfigStore.instance().store(name="dynamics_benchmark_schema", node=DynamicsBenchmarkConfig)
ConfigStore.instance().store(name="eval_nie_schema", node=EvalNIEConfig)
