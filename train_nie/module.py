"""The LightningModule that pretrains the NIE's affine predictor.

A batch from :class:`data.dataset.TransitionDataModule` is turned into
keypoints and their ground-truth motion on the device (vectorised, see
``nie_models.keypoints``), the visual encoder and the NIE predict the moved
keypoints for all actions, and the L1 loss is taken on the executed action.
"""

from __future__ import annotations

from dataclasses import asdict

import lightning as L
import torch
import torch.nn.functional as F

from nie_models import ego
from nie_models.checkpoint import FORMAT, load_nie
from nie_models.encoders import VisualEncoder
from nie_models.keypoints import NUM_KEYPOINTS, egomotion_keypoints, extract_keypoints, target_keypoints
from nie_models.nie import NeuralInteractionEngine, NIEConfig, nie_loss

NAV_ACTIONS = (0, 1, 2, 3, 4)
PUSH_ACTIONS = (5, 6, 7, 8)


def pushed_category(batch: dict) -> torch.Tensor:
    """Category slot of the pushed object, -1 when nothing was pushed."""
    idx = batch["pushed_index"]
    cat = batch["object_category"].gather(1, idx.clamp(min=0)[:, None])[:, 0]
    return torch.where(idx >= 0, cat, torch.full_like(cat, -1))


REFUSAL_WEIGHT = 1.0  # of the refusal term in the ego-exact engine's loss


def ego_exact_loss(outputs: dict, prepared: dict, camera_after: torch.Tensor) -> dict:
    """The ego-exact engine's training loss: {"loss", "all_slots", "refusal"}, each (value, count).

    - ``all_slots``: the L1 of the executed action over every observed slot (for a push the objects it
      does not reach too, which stay where they are: that is how ``push_weight`` learns which slot a push
      reaches; the open-loop benchmark counts them all);
    - ``refusal``: binary cross-entropy of ``refusal_logit`` on the MoveAheads, the label being whether the
      camera stayed put (its translation moved less than a micrometre);
    - ``loss`` = all_slots + REFUSAL_WEIGHT * refusal.
    """
    predicted, action, mask = outputs["predicted"], prepared["action"], prepared["mask"]
    chosen = predicted[torch.arange(len(action), device=action.device), :, action]  # B,C,K,3
    err = (chosen - prepared["target"]).abs().sum(dim=(2, 3))  # B,C
    n = mask.sum()
    all_slots = (err * mask).sum() / (n.clamp(min=1) * NUM_KEYPOINTS * 3)
    ahead = action == 0
    stayed = (camera_after[:, :3, 3] - prepared["camera"][:, :3, 3]).norm(dim=-1) < 1e-6
    bce = F.binary_cross_entropy_with_logits(outputs["refusal_logit"], stayed.to(chosen.dtype), reduction="none")
    refusal = (bce * ahead).sum() / ahead.sum().clamp(min=1)
    loss = all_slots + REFUSAL_WEIGHT * refusal
    return {"loss": (loss, n), "all_slots": (all_slots, n), "refusal": (refusal, ahead.sum())}


class NIEPretraining(L.LightningModule):
    def __init__(self, resolution: int, nie: dict | None = None, lr: float = 1e-3, weight_decay: float = 0.0):
        super().__init__()
        self.save_hyperparameters()
        self.nie_config = NIEConfig(**(nie or {}))
        self.encoder = VisualEncoder(resolution, self.nie_config.visual_dim) if self.nie_config.use_visual else None
        self.nie = NeuralInteractionEngine(self.nie_config)

    # ------------------------------------------------------------------ core
    def prepare(self, batch: dict, keypoints: dict | None = None) -> dict:
        """Keypoints, targets and the reference predictors for a batch; ``keypoints``: other
        masks' (``keypoints_from_categories``) instead of the simulator's."""
        kp = extract_keypoints(batch) if keypoints is None else keypoints
        scene = ego.depth_points(batch["depth"], batch["intrinsics"]) if self.nie_config.ego_exact else None
        return {
            "keypoints": kp["points"],
            "mask": kp["mask"],
            "target": target_keypoints(batch, kp),
            "egomotion": egomotion_keypoints(batch, kp),
            "pushed_category": pushed_category(batch),
            "action": batch["action"],
            "camera": batch["camera_before"],  # world-from-camera: what the ego-exact engine takes
            "scene_points": scene,  # and the depth image's points (ego.depth_points)
        }

    def forward(self, batch: dict, prepared: dict) -> tuple[torch.Tensor, torch.Tensor]:
        visual = self.encoder(batch["rgb"], batch["depth"]) if self.encoder is not None else None
        return self.nie(prepared["keypoints"], prepared["mask"], visual, prepared["camera"], prepared["scene_points"])

    def _losses(self, batch: dict, references: bool = True) -> dict:
        """{name: (mean L1 per coordinate, counted slots)}: the loss, and with
        ``references`` the static and ego-motion predictors and per action group.

        The ego-exact engine's loss is :func:`ego_exact_loss` (every observed slot, and its refusal
        term); ``l1`` is then the L1 the others are trained and compared on."""
        p = self.prepare(batch)
        if self.nie_config.ego_exact:
            visual = self.encoder(batch["rgb"], batch["depth"]) if self.encoder is not None else None
            outputs = self.nie.ego_outputs(p["keypoints"], p["mask"], visual, p["camera"], p["scene_points"])
            predicted = outputs["predicted"]
        else:
            predicted, _ = self(batch, p)
        args = (p["mask"], p["action"], p["pushed_category"])
        out = {"loss": nie_loss(predicted, p["target"], *args)}
        if self.nie_config.ego_exact:
            out["l1"] = out["loss"]
            out |= ego_exact_loss(outputs, p, batch["camera_after"])
        if not references:
            return out
        with torch.no_grad():
            static = p["keypoints"][:, :, None].expand_as(predicted)
            ego = p["egomotion"][:, :, None].expand_as(predicted)
            out["static"] = nie_loss(static, p["target"], *args)
            out["egomotion"] = nie_loss(ego, p["target"], *args)
            for group, actions in (("nav", NAV_ACTIONS), ("push", PUSH_ACTIONS)):
                sel = torch.isin(p["action"], torch.tensor(actions, device=p["action"].device))
                for name, pred in (("nie", predicted), ("static", static), ("egomotion", ego)):
                    out[f"{group}/{name}"] = nie_loss(pred, p["target"], *args, valid=sel)
        return out

    def training_step(self, batch, _):
        loss, _ = self._losses(batch, references=False)["loss"]
        self.log("train/loss", loss, prog_bar=True, batch_size=len(batch["action"]))
        return loss

    def validation_step(self, batch, _):
        self._log_eval("val", batch)

    def test_step(self, batch, _):
        self._log_eval("test", batch)

    def _log_eval(self, split: str, batch: dict) -> None:
        # Each value is a mean over its counted slots; weight it by that count
        # so the epoch value is the mean over all counted slots, not over batches.
        for name, (value, n) in self._losses(batch).items():
            if n > 0:
                self.log(f"{split}/{name}", value, batch_size=int(n), sync_dist=True, prog_bar=name == "loss")

    def configure_optimizers(self):
        # fused: one kernel for all parameters, several times faster on CPU
        return torch.optim.Adam(
            self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay, fused=True
        )

    # ---------------------------------------------------------------- export
    def export(self) -> dict:
        """What the RL stage needs to rebuild the engine: weights and config."""
        return {
            "format": FORMAT,
            "resolution": self.hparams.resolution,
            "nie_config": asdict(self.nie_config),
            "nie": self.nie.state_dict(),
            "encoder": self.encoder.state_dict() if self.encoder is not None else None,
        }

    @classmethod
    def from_export(cls, path) -> NIEPretraining:
        """Rebuild the module around an exported ``nie.pt``."""
        nie, encoder, meta = load_nie(path)
        module = cls(meta["resolution"], meta["nie_config"])
        module.nie.load_state_dict(nie.state_dict())
        if encoder is not None:
            module.encoder.load_state_dict(encoder.state_dict())
        return module
