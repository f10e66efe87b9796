"""Keypoint predictors other than the NIE's affine one: the dynamics benchmark's models.

Each is a drop-in for :meth:`NeuralInteractionEngine.predict` (``nie.predictor=NAME``):
keypoints (B,C,K,3) in the camera frame before the action, the observed-slot
mask (B,C) and, when it uses one, the visual feature (B,D) go in; the keypoints
after every action (B,C,A,K,3) come out. The engine's ``encode`` turns any of
them into the policy's features, so each is an engine for ``rl.train`` too.
Each starts as the static predictor (nothing moves), as the affine one does.

- ``displacement``: the affine predictor's MLP, over the same inputs
  [visual | keypoints | category | action], but it outputs a displacement per
  keypoint (24 numbers) instead of a 3x4 transform.
- ``rigid``: a pose predictor. From the slot's pose (its keypoint centroid and
  the keypoints about it, which fix orientation and extent), category and the
  action it outputs an SE(3) motion about the centroid (axis-angle rotation and
  translation). Non-visual unless ``use_visual``.
- ``relational``: an object-centric graph network after KINet (Rezazadeh et al.
  2022), over object slots rather than keypoints: each observed slot is a node,
  one round of messages passes between every pair of observed slots for each
  action (conditioned on their relative position), and each node outputs its
  keypoints' displacement. With ``use_visual`` the nodes also see the image.

Shapes: B batch, C = 20 categories (slots), A = 10 actions, K = 8 keypoints, H hidden.
"""

from __future__ import annotations

import torch
from torch import nn

from cli import UsageError
from nie_models.keypoints import NUM_KEYPOINTS
from sim.actions import Action
from sim.vocab import NUM_CATEGORIES

POINTS = 3 * NUM_KEYPOINTS  # one slot's keypoints, flattened


def linear_of_parts(linear: nn.Linear, parts: list[torch.Tensor]) -> torch.Tensor:
    """``linear(cat(parts, -1))`` for parts that broadcast against each other, without the cat.

    A linear map of a concatenation is the sum of maps of its parts: each part
    goes through its own columns of the weight at its own (small) shape and the
    sums broadcast, e.g. per slot (B,C,1,E) + per action (1,1,A,E) -> (B,C,A,H).
    """
    weights = linear.weight.split([p.shape[-1] for p in parts], dim=1)
    out = linear.bias
    for part, weight in zip(parts, weights):
        out = out + part @ weight.T
    return out


def zero_last(mlp: nn.Sequential) -> nn.Sequential:
    """Zero the output layer, so the predictor starts as the static one."""
    nn.init.zeros_(mlp[-1].weight)
    nn.init.zeros_(mlp[-1].bias)
    return mlp


def skew(v: torch.Tensor) -> torch.Tensor:
    """(..., 3) -> (..., 3, 3) cross-product matrices."""
    zero = torch.zeros_like(v[..., 0])
    x, y, z = v.unbind(-1)
    return torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1).unflatten(-1, (3, 3))


class _SlotActionMLP(nn.Module):
    """Shared by ``displacement`` and ``rigid``: an MLP per (slot, action) over
    [visual | slot features | category | action] -> ``out_dim`` numbers."""

    def __init__(self, config, slot_dim: int, out_dim: int):
        super().__init__()
        self.use_visual = config.use_visual
        e, h = config.embed_dim, config.hidden_dim
        self.slot_embed = nn.Sequential(nn.Linear(slot_dim, 32), nn.Tanh(), nn.Linear(32, e), nn.Tanh())
        self.category_embed = nn.Embedding(NUM_CATEGORIES, e)
        self.action_embed = nn.Embedding(len(Action), e)  # one per action (nie.NUM_ACTIONS)
        first = nn.Linear(3 * e + (config.visual_dim if config.use_visual else 0), h)
        self.mlp = zero_last(nn.Sequential(first, nn.ReLU(), nn.Linear(h, h), nn.ReLU(), nn.Linear(h, out_dim)))

    def forward(self, slot_features: torch.Tensor, visual: torch.Tensor | None) -> torch.Tensor:
        """slot_features (B,C,F) -> (B,C,A,out_dim)."""
        parts = [
            self.slot_embed(slot_features)[:, :, None],
            self.category_embed.weight[None, :, None],
            self.action_embed.weight[None, None],
        ]
        if self.use_visual:
            if visual is None:
                raise UsageError("this predictor uses the visual feature; pass visual=(B, visual_dim)")
            parts.insert(0, visual[:, None, None])
        return self.mlp[1:](linear_of_parts(self.mlp[0], parts))


class DisplacementPredictor(nn.Module):
    def __init__(self, config):
        super().__init__()
        self.net = _SlotActionMLP(config, POINTS, POINTS)

    def forward(self, keypoints, mask, visual=None):
        b = keypoints.shape[0]
        delta = self.net(keypoints.reshape(b, NUM_CATEGORIES, POINTS), visual)
        return keypoints[:, :, None] + delta.unflatten(-1, (NUM_KEYPOINTS, 3))


class RigidPosePredictor(nn.Module):
    def __init__(self, config):
        super().__init__()
        self.net = _SlotActionMLP(config, 3 + POINTS, 6)

    def forward(self, keypoints, mask, visual=None):
        b = keypoints.shape[0]
        centroid = keypoints.mean(dim=2, keepdim=True)  # B,C,1,3
        about = keypoints - centroid
        pose = torch.cat([centroid[:, :, 0], about.reshape(b, NUM_CATEGORIES, POINTS)], dim=-1)
        motion = self.net(pose, visual)  # B,C,A,6
        rotation = torch.linalg.matrix_exp(skew(motion[..., :3]))  # B,C,A,3,3 (exp of axis-angle)
        moved = torch.einsum("bcaij,bckj->bcaki", rotation, about)
        return moved + centroid[:, :, None] + motion[..., None, 3:]


class RelationalPredictor(nn.Module):
    def __init__(self, config):
        super().__init__()
        self.use_visual = config.use_visual
        e, h = config.embed_dim, config.hidden_dim
        node_in = POINTS + e + (config.visual_dim if config.use_visual else 0)
        self.category_embed = nn.Embedding(NUM_CATEGORIES, e)
        self.action_embed = nn.Embedding(len(Action), e)  # one per action (nie.NUM_ACTIONS)
        self.node = nn.Sequential(nn.Linear(node_in, h), nn.ReLU(), nn.Linear(h, h), nn.ReLU())
        # message from slot j to slot i under action a: [h_i | h_j | c_j - c_i | action]
        self.message = nn.Sequential(nn.Linear(2 * h + 3 + e, h), nn.ReLU(), nn.Linear(h, h), nn.ReLU())
        # node i's keypoint displacement under action a: [h_i | mean message | action]
        self.update = zero_last(nn.Sequential(nn.Linear(2 * h + e, h), nn.ReLU(), nn.Linear(h, POINTS)))

    def forward(self, keypoints, mask, visual=None):
        b = keypoints.shape[0]
        mask = mask.to(keypoints.dtype)
        centroid = keypoints.mean(dim=2)  # B,C,3
        about = (keypoints - centroid[:, :, None]).reshape(b, NUM_CATEGORIES, POINTS)
        parts = [about, self.category_embed.weight.expand(b, -1, -1)]
        if self.use_visual:
            if visual is None:
                raise UsageError("this predictor uses the visual feature; pass visual=(B, visual_dim)")
            parts.insert(0, visual[:, None].expand(-1, NUM_CATEGORIES, -1))
        node = self.node(torch.cat(parts, dim=-1))  # B,C,H
        action = self.action_embed.weight  # A,E
        # first message layer by parts: (receiver i, sender j, action a) broadcast to B,C,C,A,H;
        # the relative position c_j - c_i is linear, so it splits into a sender and a receiver term
        first = self.message[0]
        w_i, w_j, w_rel, w_a = first.weight.split([node.shape[-1], node.shape[-1], 3, action.shape[-1]], dim=1)
        receiver = node @ w_i.T - centroid @ w_rel.T  # B,C,H
        sender = node @ w_j.T + centroid @ w_rel.T
        hidden = receiver[:, :, None, None] + sender[:, None, :, None] + (action @ w_a.T + first.bias)
        messages = self.message[1:](hidden)  # B,C(i),C(j),A,H
        # mean over the observed senders other than the receiver
        senders = mask[:, None, :] * (1 - torch.eye(NUM_CATEGORIES, dtype=mask.dtype, device=mask.device))
        pooled = torch.einsum("bij,bijah->biah", senders, messages) / senders.sum(-1).clamp(min=1)[..., None, None]
        delta = self.update[1:](linear_of_parts(self.update[0], [node[:, :, None], pooled, action[None, None]]))
        return keypoints[:, :, None] + delta.unflatten(-1, (NUM_KEYPOINTS, 3))


PREDICTORS = {
    "displacement": DisplacementPredictor,
    "rigid": RigidPosePredictor,
    "relational": RelationalPredictor,
}
