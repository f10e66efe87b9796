"""The settings of ``python -m train_nie`` and ``python -m train_nie.eval``, each with its one default.

The YAML files in ``conf/`` compose these schemas and set nothing else; any
field is a Hydra override away (``max_epochs=2``, ``nie.use_visual=false``,
``trainer.accelerator=gpu``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore

from nie_models.nie import NIEConfig


def _trainer_defaults() -> dict[str, Any]:
    """Passed to ``lightning.Trainer``: multi-GPU and multi-node training by config alone."""
    return {
        "accelerator": "auto",
        "devices": 1,
        "num_nodes": 1,
        "strategy": "auto",  # e.g. ddp
        "precision": "32-true",
        "log_every_n_steps": 10,
        "enable_progress_bar": True,
        "gradient_clip_val": 1.0,
        "limit_train_batches": 1.0,
        "limit_val_batches": 1.0,
    }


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
    nie: NIEConfig = field(default_factory=NIEConfig)  # nie.use_visual=false: the paper's "NIE w/o VO"
    trainer: dict[str, Any] = field(default_factory=_trainer_defaults)
    plots: PlotsConfig = field(default_factory=PlotsConfig)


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


ConfigStore.instance().store(name="train_nie_schema", node=TrainNIEConfig)
ConfigStore.instance().store(name="eval_nie_schema", node=EvalNIEConfig)
