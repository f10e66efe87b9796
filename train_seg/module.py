"""The LightningModule that trains the segmenter: cross-entropy + dice, IoU per category.

Targets come from the ground-truth ``segmentation`` of a data batch (the
category of the object id at each pixel, see
``nie_models.segmenter.category_targets``). Validation and test keep one
:class:`~torchmetrics.classification.MulticlassJaccardIndex` each over the
whole epoch: IoU per class from all its pixels, not a mean over batches.
"""

from __future__ import annotations

import math

import lightning as L
import torch
import torch.nn.functional as F
from torch import nn
from torchmetrics.classification import MulticlassJaccardIndex

from nie_models.segmenter import CLASS_NAMES, NUM_CLASSES, Segmenter, SegmenterConfig, category_targets


def dice_loss(logits: torch.Tensor, target: torch.Tensor, eps: float = 1.0) -> torch.Tensor:
    """1 - soft dice per class, averaged over the classes present in the batch's target
    (an absent class has no overlap to score; its false positives are cross-entropy's)."""
    prob = logits.softmax(1)
    onehot = F.one_hot(target, NUM_CLASSES).permute(0, 3, 1, 2).to(prob.dtype)
    inter = (prob * onehot).sum((0, 2, 3))
    size = onehot.sum((0, 2, 3))
    dice = (2 * inter + eps) / (prob.sum((0, 2, 3)) + size + eps)
    present = size > 0
    return (1 - dice[present]).mean()


def iou_metric() -> MulticlassJaccardIndex:
    """IoU per class; NaN for a class neither in the target nor predicted (left out of means)."""
    return MulticlassJaccardIndex(num_classes=NUM_CLASSES, average=None, zero_division=float("nan"))


class SegmenterTraining(L.LightningModule):
    def __init__(
        self,
        resolution: int,
        model: dict | None = None,
        lr: float = 1e-2,
        weight_decay: float = 1e-4,
        dice_weight: float = 1.0,
    ):
        super().__init__()
        self.save_hyperparameters()
        self.segmenter = Segmenter(SegmenterConfig(**(model or {})))
        self.iou = nn.ModuleDict({split: iou_metric() for split in ("val", "test")})
        self.test_report: dict = {}  # per-class IoU and pixel counts of the last test epoch

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        return self.segmenter(rgb, depth)

    def losses(self, logits: torch.Tensor, target: torch.Tensor) -> dict[str, torch.Tensor]:
        ce = F.cross_entropy(logits, target)
        dice = dice_loss(logits, target)
        return {"loss": ce + self.hparams.dice_weight * dice, "ce": ce, "dice": dice}

    def training_step(self, batch, _):
        rgb, depth, target = batch["rgb"], batch["depth"], category_targets(batch)
        # mirror half the frames: no category depends on left and right, and unseen scenes are the test
        flip = torch.rand(len(rgb), device=rgb.device) < 0.5
        rgb, depth, target = (
            torch.where(flip.view(-1, *[1] * (x.dim() - 1)), x.flip(-1), x) for x in (rgb, depth, target)
        )
        out = self.losses(self(rgb, depth), target)
        for name, value in out.items():
            self.log(f"train/{name}", value, prog_bar=name == "loss", batch_size=len(rgb))
        return out["loss"]

    def _eval_step(self, split: str, batch: dict) -> None:
        target = category_targets(batch)
        logits = self(batch["rgb"], batch["depth"])
        self.log(f"{split}/loss", self.losses(logits, target)["loss"], batch_size=len(target), sync_dist=True)
        self.iou[split].update(logits.argmax(1), target)

    def _eval_epoch_end(self, split: str) -> tuple[torch.Tensor, torch.Tensor]:
        """Logs the mean IoUs; returns IoU and target pixels per class."""
        metric = self.iou[split]
        per_class = metric.compute()
        self.log(f"{split}/miou", per_class.nanmean(), prog_bar=True)  # background included
        self.log(f"{split}/miou_objects", per_class[1:].nanmean())  # the 20 categories
        with metric.sync_context():  # the confusion matrix of every process
            pixels = metric.confmat.sum(1)
        metric.reset()
        return per_class, pixels

    def validation_step(self, batch, _):
        self._eval_step("val", batch)

    def on_validation_epoch_end(self):
        self._eval_epoch_end("val")

    def test_step(self, batch, _):
        self._eval_step("test", batch)

    def on_test_epoch_end(self):
        per_class, pixels = self._eval_epoch_end("test")
        self.test_report = {
            "iou": {name: float(v) for name, v in zip(CLASS_NAMES, per_class)},
            "pixels": {name: int(n) for name, n in zip(CLASS_NAMES, pixels)},
        }

    def configure_optimizers(self):
        opt = torch.optim.AdamW(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
        total = max(1, self.trainer.estimated_stepping_batches)
        # cosine decay to 0 over max_epochs; a resumed run with more epochs stretches it from where it is
        cosine = torch.optim.lr_scheduler.LambdaLR(
            opt, lambda step: 0.5 * (1 + math.cos(math.pi * min(step / total, 1)))
        )
        return {"optimizer": opt, "lr_scheduler": {"scheduler": cosine, "interval": "step"}}
