"""A learned segmenter for test time: per-pixel object category from RGB (and depth).

The paper trains with ground-truth masks and tests with a Mask R-CNN fine-tuned
on its training scenes (21 classes: background and the 20 object categories).
This is the same job as semantic segmentation, which is all the keypoints need
(one union mask per category slot): a compact U-Net, written here because
torchvision (and so timm and segmentation-models-pytorch, which need it) has
no wheel that works with the project's CPU torch, and pretrained weights
cannot be fetched anyway.

Classes: 0 = background (no movable object), k + 1 = category k of
:data:`sim.catalog.CATEGORIES`, as ``sim.world.World.category_map``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from cli import MissingInput, UsageError
from data.atomic import atomic_path
from data.torch_file import load_torch_file
from nie_models.encoders import DEPTH_SCALE_M
from nie_models.keypoints import category_map
from sim.vocab import CATEGORIES

NUM_CLASSES = len(CATEGORIES) + 1
CLASS_NAMES = ("background", *CATEGORIES)
FORMAT = "pushnav-segmenter-1"
BACKGROUND_SHARE = 0.92  # of the pixels, in a 64 px random-policy dataset of all 120 scenes


@dataclass
class SegmenterConfig:
    width: int = 16  # channels at full resolution, doubled at each level down
    levels: int = 3  # poolings by 2: the input is padded to a multiple of 2**levels
    use_depth: bool = True  # depth as a fourth input channel


def _conv(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


def _double_conv(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(_conv(cin, cout), _conv(cout, cout))


class _Up(nn.Module):
    """Deeper features to the skip's width (1x1), upsampled, added to the skip, one 3x3 conv.

    Adding instead of concatenating (as an FPN) makes the decoder about a
    quarter of a U-Net's: it was two thirds of the network's time on the CPU.
    """

    def __init__(self, cin: int, cout: int):
        super().__init__()
        self.lateral = nn.Conv2d(cin, cout, 1, bias=False)
        self.fuse = _conv(cout, cout)

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(self.lateral(x), size=skip.shape[-2:], mode="bilinear", align_corners=False)
        return self.fuse(x + skip)


class Segmenter(nn.Module):
    """(rgb uint8 Bx3xHxW, depth float Bx1xHxW metres) -> logits B x 21 x H x W.

    A U-Net-shaped encoder (two 3x3 convolutions per level, max-pooling
    between) with a light additive decoder: the full-resolution skip keeps
    small objects (an apple a few metres away is a few pixels at 64 px).
    """

    def __init__(self, config: SegmenterConfig | None = None):
        super().__init__()
        self.config = config or SegmenterConfig()
        w, n = self.config.width, self.config.levels
        widths = [w * 2**i for i in range(n + 1)]
        self.down = nn.ModuleList([_double_conv(3 + self.config.use_depth, widths[0])])
        self.down.extend(_double_conv(widths[i], widths[i + 1]) for i in range(n))
        self.up = nn.ModuleList(_Up(widths[i + 1], widths[i]) for i in reversed(range(n)))
        self.head = nn.Conv2d(widths[0], NUM_CLASSES, 1)
        # start from the class prior (background is ~92 % of the pixels), not from a uniform
        # guess: otherwise the first hundred or so steps learn only that
        nn.init.constant_(self.head.bias, math.log((1 - BACKGROUND_SHARE) / len(CATEGORIES)))
        nn.init.constant_(self.head.bias[:1], math.log(BACKGROUND_SHARE))

    def forward(self, rgb: torch.Tensor, depth: torch.Tensor | None = None) -> torch.Tensor:
        x = rgb.float() / 255.0
        if self.config.use_depth:
            x = torch.cat([x, depth.float() / DEPTH_SCALE_M], dim=1)
        h, w = x.shape[-2:]
        m = 2**self.config.levels
        x = F.pad(x, (0, -w % m, 0, -h % m), mode="replicate")
        skips = []
        for i, block in enumerate(self.down):
            x = block(x if i == 0 else F.max_pool2d(x, 2))
            skips.append(x)
        for block, skip in zip(self.up, reversed(skips[:-1])):
            x = block(x, skip)
        return self.head(x)[..., :h, :w]


@torch.no_grad()
def predict_categories(model: Segmenter, rgb: torch.Tensor, depth: torch.Tensor | None = None) -> torch.Tensor:
    """(B,H,W) int64 category map: 0 background, k + 1 category k, as
    ``nie_models.keypoints.corner_pixels`` takes it. Puts the model in eval mode."""
    model.eval()
    return model(rgb, depth).argmax(1)


def category_targets(batch: dict) -> torch.Tensor:
    """(B,H,W) int64 ground-truth classes of a data batch: the category + 1 of the object id in
    ``segmentation`` (every visible movable object, in reach or not), 0 where there is none."""
    return category_map(batch["segmentation"], batch["object_id"], batch["object_category"], batch["object_mask"])


def save_segmenter(model: Segmenter, path: str | Path, **meta) -> None:
    """Weights, config and ``meta`` (resolution, dataset, metrics) in one file."""
    blob = {"format": FORMAT, "config": asdict(model.config), "classes": CLASS_NAMES, **meta}
    with atomic_path(path) as tmp:  # a killed export leaves the old file, never a torn one
        torch.save(blob | {"state_dict": model.state_dict()}, tmp)


def load_segmenter(path: str | Path, map_location="cpu") -> tuple[Segmenter, dict]:
    """(the segmenter in eval mode, the file's metadata), without Lightning."""
    path = Path(path)
    if not path.exists():
        raise MissingInput(f"{path}: no segmenter here; train one with `python -m train_seg data=DIR`")
    blob = load_torch_file(path, "train it again with `python -m train_seg data=DIR`", map_location)
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        found = blob.get("format") if isinstance(blob, dict) else "?"
        raise UsageError(f"{path}: not a pushnav segmenter file (format {found})")
    if tuple(blob["classes"]) != CLASS_NAMES:
        raise UsageError(f"{path}: trained for other classes than sim.catalog.CATEGORIES; retrain it")
    model = Segmenter(SegmenterConfig(**blob["config"]))
    model.load_state_dict(blob["state_dict"])
    model.eval()
    return model, {k: v for k, v in blob.items() if k != "state_dict"}
