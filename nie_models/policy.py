"""Actor-critic policies of the paper and its baselines, one class with switches.

RGB and depth CNNs fused to 512 (``VisualEncoder``), the goal (distance,
angle) and, for ObjPlace, the object's category, optionally a segmentation
stream (RGB-D-S), optionally the NIE's 640 action-conditioned features
(RGB-D-K, NIE), into a GRU of 512, then linear actor (10 actions) and critic
heads. CPC|A adds a one-step contrastive predictor on the GRU state.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, is_dataclass

import torch
import torch.nn.functional as F
from torch import nn

from nie_models.ego import depth_points
from nie_models.encoders import VisualEncoder, _cnn
from nie_models.gru import gru_sequence
from nie_models.nie import NUM_ACTIONS, NeuralInteractionEngine, NIEConfig
from sim.vocab import NUM_CATEGORIES


@dataclass
class ModelSettings:
    """What a zoo model may set (``conf/model/<name>.yaml`` overrides these defaults)."""

    hidden: int = 512
    segmentation: bool = False  # RGB-D-S: a CNN over the one-hot category map
    nie: bool = False  # NIE features into the policy (RGB-D-K, NIE)
    nie_config: NIEConfig = field(default_factory=NIEConfig)  # or a dict of its fields (a checkpoint's)
    nie_alpha: float = 0.0  # weight of L_NIE in the PPO objective (0: RGB-D-K, 3: the paper's NIE)
    nie_separate_encoder: bool = False  # the NIE keeps its own visual encoder (a pretrained copy, or its own)
    nie_detach_summary: bool = False  # the engine's summary enters the GRU detached: the policy cannot train it
    cpca: bool = False  # CPC|A auxiliary loss
    cpca_weight: float = 1.0


@dataclass
class PolicyConfig(ModelSettings):
    """A model's settings for one task and image size: all ActorCritic needs."""

    resolution: int = 64
    task: str = "obsnav"

    def to_dict(self) -> dict:
        return asdict(self)  # nie_config becomes a plain dict too


class ActorCritic(nn.Module):
    def __init__(self, config: PolicyConfig):
        super().__init__()
        self.config = cfg = config
        self.encoder = VisualEncoder(cfg.resolution)
        width = self.encoder.dim + 32
        self.goal = nn.Sequential(nn.Linear(3, 32), nn.ReLU())
        if cfg.task == "objplace":
            self.category = nn.Embedding(NUM_CATEGORIES + 1, 32)
            width += 32
        if cfg.segmentation:
            self.segmentation = _cnn(NUM_CATEGORIES + 1, cfg.resolution, 512)
            width += 512
        self.nie = None
        if cfg.nie:
            nie_config = cfg.nie_config if is_dataclass(cfg.nie_config) else NIEConfig(**cfg.nie_config)
            self.nie = NeuralInteractionEngine(nie_config)
            self.nie_encoder = VisualEncoder(cfg.resolution) if cfg.nie_separate_encoder else None
            width += self.nie.out_dim
        self.gru = nn.GRU(width, cfg.hidden)
        self.actor = nn.Linear(cfg.hidden, NUM_ACTIONS)
        self.critic = nn.Linear(cfg.hidden, 1)
        nn.init.orthogonal_(self.actor.weight, 0.01)
        nn.init.zeros_(self.actor.bias)
        if cfg.cpca:
            self.action_embed = nn.Embedding(NUM_ACTIONS, 32)
            self.cpca_head = nn.Sequential(nn.Linear(cfg.hidden + 32, 512), nn.ReLU(), nn.Linear(512, self.encoder.dim))

    @property
    def nie_frozen(self) -> bool:
        """A frozen engine (and its own encoder) gives the same output in every PPO epoch."""
        if self.nie is None or any(p.requires_grad for p in self.nie.parameters()):
            return False
        return self.nie_encoder is None or not any(p.requires_grad for p in self.nie_encoder.parameters())

    @property
    def learns_nie(self) -> bool:
        """L_NIE trains the engine (alpha > 0 and its weights not frozen): rollouts then keep its targets."""
        if self.nie is None or self.config.nie_alpha <= 0:
            return False
        return any(p.requires_grad for p in self.nie.parameters())

    @property
    def input_keys(self) -> tuple[str, ...]:
        """The observations this policy reads (what a rollout keeps for the update)."""
        keys = ["rgb", "depth", "goal"]
        keys += ["category"] * (self.config.task == "objplace") + ["segmentation"] * self.config.segmentation
        keys += ["keypoints", "keypoint_mask"] * (self.nie is not None)
        keys += ["camera_pose", "intrinsics"] * (self.nie is not None and self.nie.needs_camera)  # ego-exact
        return tuple(keys)

    def initial_state(self, batch: int) -> torch.Tensor:
        return torch.zeros(1, batch, self.config.hidden, device=self.actor.weight.device)

    def features(self, obs: dict, nie_features: torch.Tensor | None = None) -> tuple[torch.Tensor, dict]:
        """Per-step inputs of the GRU for a flat batch of observations.

        ``nie_features``: a frozen engine's output for these observations, kept
        from the rollout so that the PPO epochs need not recompute it.
        """
        rgb = obs["rgb"].permute(0, 3, 1, 2)
        depth = obs["depth"].permute(0, 3, 1, 2)
        visual = self.encoder(rgb, depth)
        goal = obs["goal"].float()
        parts = [visual, self.goal(torch.stack([goal[:, 0], goal[:, 1].cos(), goal[:, 1].sin()], -1))]
        aux = {"visual": visual}
        if self.config.task == "objplace":
            parts.append(self.category(obs["category"].long()))
        if self.config.segmentation:
            onehot = F.one_hot(obs["segmentation"].long(), NUM_CATEGORIES + 1).permute(0, 3, 1, 2).float()
            parts.append(self.segmentation(onehot))
        if self.nie is not None:
            if nie_features is not None and self.nie_frozen:
                summary = nie_features
            else:
                nie_visual = None
                if self.nie.config.use_visual:
                    nie_visual = self.nie_encoder(rgb, depth) if self.nie_encoder is not None else visual
                camera = scene = None
                if self.nie.needs_camera:  # the ego-exact engine: world-from-camera and the depth's points
                    camera, scene = obs["camera_pose"], depth_points(obs["depth"][..., 0], obs["intrinsics"])
                predicted, summary = self.nie(
                    obs["keypoints"].float(), obs["keypoint_mask"].bool(), nie_visual, camera, scene
                )
                aux["nie_predicted"] = predicted
            aux["nie_summary"] = summary
            parts.append(summary.detach() if self.config.nie_detach_summary else summary)
        return torch.cat(parts, -1), aux

    def forward(self, obs: dict, state: torch.Tensor, starts: torch.Tensor, nie_features: torch.Tensor | None = None):
        """obs: tensors of shape (T*B, ...); state (1,B,H); starts (T,B) 1 where an episode begins.

        Returns logits (T*B, actions), values (T*B,), the final state, and auxiliaries
        (``nie_summary`` among them: what ``nie_features`` takes back).
        """
        x, aux = self.features(obs, nie_features)
        t, b = starts.shape
        x = x.reshape(t, b, -1)
        h, state = self.recurrent(x, state, starts)
        h = h.reshape(t * b, -1)
        aux["hidden"] = h
        return self.actor(h), self.critic(h).squeeze(-1), state, aux

    def recurrent(self, x: torch.Tensor, state: torch.Tensor, starts: torch.Tensor):
        """The GRU over x (T,B,F), its memory zeroed wherever an episode starts.

        Training (gradients on) goes through ``nie_models.gru.gru_sequence``, whose
        backward forms each weight gradient in one product over the whole rollout;
        nn.GRU's accumulates them step by step, which was a third of a PPO update
        on CPU. Without gradients (rollouts, evaluation) nn.GRU runs once per span
        between steps where any environment starts. Both are tested against a
        step-by-step loop.
        """
        x = x.float()  # the GRU runs in float32 also under bf16 autocast (its memory accumulates over steps)
        with torch.autocast(x.device.type, enabled=False):
            if torch.is_grad_enabled():
                return gru_sequence(self.gru, x, state, starts)
            cuts = [0, *(k for k in torch.nonzero(starts.any(dim=1)).flatten().tolist() if k > 0), len(x)]
            outs = []
            for begin, end in zip(cuts[:-1], cuts[1:]):
                state = state * (1.0 - starts[begin]).view(1, -1, 1)
                out, state = self.gru(x[begin:end], state)
                outs.append(out)
        return torch.cat(outs), state

    def cpca_loss(self, aux: dict, actions: torch.Tensor, starts: torch.Tensor) -> torch.Tensor:
        """InfoNCE: from h_t and a_t pick z_{t+1} among the minibatch's next embeddings."""
        t, b = starts.shape
        h = aux["hidden"].reshape(t, b, -1)[:-1]
        z_next = aux["visual"].reshape(t, b, -1)[1:]
        a = self.action_embed(actions.reshape(t, b)[:-1].long())
        valid = (1.0 - starts[1:]).bool().flatten()  # z_{t+1} of the same episode
        if valid.sum() < 2:
            return h.sum() * 0.0
        pred = self.cpca_head(torch.cat([h, a], -1)).flatten(0, 1)[valid]
        target = z_next.flatten(0, 1)[valid]
        logits = pred @ target.T / pred.shape[-1] ** 0.5
        return F.cross_entropy(logits.float(), torch.arange(len(logits), device=logits.device))
