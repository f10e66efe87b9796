"""The settings of ``python -m train_seg``, each with its one default.

``conf/train_seg.yaml`` composes this schema and sets nothing else; any field
is a Hydra override away (``max_epochs=2``, ``model.use_depth=false``,
``trainer.max_time=00:00:10:00``, ``trainer.accelerator=gpu``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hydra.core.config_store import ConfigStore

from cli import checks
from nie_models.segmenter import SegmenterConfig
from training.trainer import check_training, trainer_defaults


def _trainer_defaults() -> dict[str, Any]:
    """Passed to ``lightning.Trainer`` (training.trainer): time limits, devices and strategies by config alone.
    ``trainer.max_time``: e.g. 00:00:10:00 (DD:HH:MM:SS), stop after the epoch's step that passes it."""
    return trainer_defaults(max_time=None, limit_test_batches=1.0)


@dataclass
class TrainSegConfig:
    data: str = "datasets/kitchens"  # a dataset directory made by `python -m collect`
    out: str = "runs/train_seg/${basename:${data}}"
    export: str = "checkpoints/seg/segmenter.pt"  # weights + config, read by nie_models.segmenter.load_segmenter
    seed: int = 0
    batch_size: int = 16  # on 2 cores more steps of fewer frames learned faster than fewer of 32
    torch_threads: int = 0  # 0: torch's default; 1 when other jobs share the cores (2 threads then stall)
    num_workers: int = 0  # decode in the training process: on 2 cores workers slow torch more than they help
    max_epochs: int = 10
    max_objects: int = 16
    shuffle_window: int = 32  # row groups (32 frames of one episode each) whose rows are shuffled together
    lr: float = 0.01  # AdamW, decayed to 0 along a cosine over max_epochs
    weight_decay: float = 0.0001
    # background is ~92 % of the pixels and an apple ~0.003 %: the dice term weighs
    # each class present in a batch alike, where inverse-frequency CE weights would
    # span four orders of magnitude. 0 gives plain cross-entropy.
    dice_weight: float = 1.0
    resume: bool = True  # continue from out/checkpoints/last.ckpt if it is there
    model: SegmenterConfig = field(default_factory=SegmenterConfig)
    trainer: dict[str, Any] = field(default_factory=_trainer_defaults)
    force: bool = False  # write `export` over a file that is no segmenter of this dataset

    def __post_init__(self):
        check_training(self)
        checks.whole("shuffle_window", self.shuffle_window, 1, why=" (row groups)")
        checks.number("dice_weight", self.dice_weight, 0)


ConfigStore.instance().store(name="train_seg_schema", node=TrainSegConfig)
