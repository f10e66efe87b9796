"""The Neural Interaction Engine (paper section 3.2, Fig. 4).

For every object category slot (20) and every action (10) the NIE predicts a
3x4 affine matrix [R | t] that moves the slot's 8 keypoints (camera frame,
before the action) to where they will be seen after the action. Then it
encodes the keypoint centroids before and after, attends over the object
slots for each action and summarises each action in 64 numbers: 10 x 64 =
640 features for the policy.

``NIEConfig.predictor`` swaps the affine predictor for another of the dynamics
benchmark's (``nie_models.predictors``: displacement, rigid pose, relational);
the encoding into the policy's features stays the same.

``NIEConfig.ego_exact`` wraps any of them into the engine exact where nothing is
pushed, "NIE (ego-exact)": the camera's motion under each action is computed from
the camera's pitch (``nie_models.ego``), not learnt, and the predictor only says
what a push adds on top of it (see :meth:`NeuralInteractionEngine.ego_outputs`).
It takes the camera pose as one more input (``camera_pose``, world-from-camera).

Shapes: B batch, C = 20 categories, A = 10 actions, K = 8 keypoints.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from cli import UsageError
from nie_models import ego
from nie_models.keypoints import NUM_KEYPOINTS
from nie_models.predictors import PREDICTORS
from sim.actions import PUSH_DIRECTIONS, Action
from sim.vocab import NUM_CATEGORIES

NUM_ACTIONS = len(Action)
PUSH_ACTIONS = torch.tensor([int(a) for a in PUSH_DIRECTIONS])


@dataclass
class NIEConfig:
    visual_dim: int = 512  # feature from the visual encoder
    use_visual: bool = True  # False: the paper's "NIE w/o VO" ablation
    embed_dim: int = 64  # keypoint, category and action embeddings
    hidden_dim: int = 64  # affine MLP width
    state_dim: int = 64  # centroid encoding
    summary_dim: int = 64  # per action, into the policy
    heads: int = 4
    # how keypoints are predicted: "affine" (the paper's 3x4 transform per slot and action) or one of
    # nie_models.predictors' ("displacement", "rigid", "relational"); encode() is the same for all
    predictor: str = "affine"
    # "NIE (ego-exact)": the camera's motion under each action computed from its pitch (nie_models.ego), the
    # predictor above run in the levelled frame for what a push adds to it, a learnt choice of the pushed slot
    # and of a refused MoveAhead; predict() then needs camera_pose (B,4,4) world-from-camera
    ego_exact: bool = False


IDENTITY_3X4 = torch.tensor([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0]])


class NeuralInteractionEngine(nn.Module):
    def __init__(self, config: NIEConfig | None = None):
        super().__init__()
        cfg = self.config = config or NIEConfig()
        e = cfg.embed_dim
        self.head = None  # another predictor in place of the affine one (nie_models.predictors)
        if cfg.predictor == "affine":
            self._build_affine(cfg)
        elif cfg.predictor in PREDICTORS:
            self.category_embed = nn.Embedding(NUM_CATEGORIES, e)  # encode()'s
            self.head = PREDICTORS[cfg.predictor](cfg)
        else:
            raise UsageError(f"nie.predictor={cfg.predictor!r}; valid: affine, {', '.join(PREDICTORS)}")
        self.state_encoder = nn.Sequential(nn.Linear(3, 32), nn.ReLU(), nn.Linear(32, cfg.state_dim), nn.ReLU())
        token = 2 * cfg.state_dim + e
        self.attention = nn.MultiheadAttention(token, cfg.heads, batch_first=True)
        self.summary = nn.Sequential(nn.Linear(token, cfg.summary_dim), nn.ReLU())
        self.out_dim = NUM_ACTIONS * cfg.summary_dim
        if cfg.ego_exact:  # made last: the other engines' modules get the weights a seed gave them before
            self.push_selection = ego.PushSelection(cfg.embed_dim)
            self.refusal = ego.RefusalHead(cfg.embed_dim, cfg.visual_dim if cfg.use_visual else 0)

    def _build_affine(self, cfg: NIEConfig) -> None:
        """The paper's predictor (its modules made in this order, so a seed gives the same weights)."""
        e = cfg.embed_dim
        self.keypoint_embed = nn.Sequential(nn.Linear(3 * NUM_KEYPOINTS, 32), nn.Tanh(), nn.Linear(32, e), nn.Tanh())
        self.category_embed = nn.Embedding(NUM_CATEGORIES, e)  # also encode()'s
        self.action_embed = nn.Embedding(NUM_ACTIONS, e)
        in_dim = 3 * e + (cfg.visual_dim if cfg.use_visual else 0)  # 704 with the visual feature
        self.affine = nn.Sequential(
            nn.Linear(in_dim, cfg.hidden_dim),
            nn.ReLU(),
            nn.Linear(cfg.hidden_dim, cfg.hidden_dim),
            nn.ReLU(),
            nn.Linear(cfg.hidden_dim, 12),
        )
        # Start as the identity transform: before training the NIE predicts
        # that nothing moves (the "static" predictor).
        nn.init.zeros_(self.affine[-1].weight)
        with torch.no_grad():
            self.affine[-1].bias.copy_(IDENTITY_3X4.flatten())

    @property
    def needs_camera(self) -> bool:
        """True when :meth:`predict` needs ``camera_pose`` (the ego-exact engine)."""
        return self.config.ego_exact

    def predict(
        self,
        keypoints: torch.Tensor,
        mask: torch.Tensor,
        visual: torch.Tensor | None = None,
        camera_pose: torch.Tensor | None = None,
        scene_points: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """keypoints (B,C,K,3), mask (B,C), visual (B,D) -> predicted keypoints (B,C,A,K,3), zero where
        a slot is unobserved. ``camera_pose`` (B,4,4) world-from-camera before the action and
        ``scene_points`` (B,N,3), the depth image's points in the camera frame (``ego.depth_points``):
        what the ego-exact engine takes (the others ignore them)."""
        if self.config.ego_exact:
            return self.ego_outputs(keypoints, mask, visual, camera_pose, scene_points)["predicted"]
        return self._predict_objects(keypoints, mask, visual)

    def ego_outputs(
        self,
        keypoints: torch.Tensor,
        mask: torch.Tensor,
        visual: torch.Tensor | None = None,
        camera_pose: torch.Tensor | None = None,
        scene_points: torch.Tensor | None = None,
    ) -> dict:
        """The ego-exact engine's prediction and what it is made of.

        With the camera's pitch h (from ``camera_pose``) every action's camera motion T_a(h) is known
        (``ego.commanded_motion``). An object that does not move is seen after action a at T_a X: that
        is the prediction for every navigation action and End, computed, not learnt. Two things are
        learnt on top: whether the world refuses a MoveAhead (``refusal_logit`` > 0: then the camera
        does not move and the prediction is X itself), and, for a push (the camera still), how the
        pushed object moves. The latter is the configured predictor's (``predictor``), run on the
        keypoints in the levelled frame (the camera pitched to 0: a push moves objects along the
        floor plane there whatever the pitch), taken back to the camera frame, and weighted by
        ``push_weight``, a softmax over the observed slots in view of which one the push reaches:
        X + w_c (M_a X - X). The refusal head also reads the corridor ahead from ``scene_points``
        (``ego.free_ahead``) when they are given (without them it reads "nothing seen").

        Returns ``predicted`` (B,C,A,K,3), ``refusal_logit`` (B,) and ``push_weight`` (B,C)."""
        if camera_pose is None:
            raise UsageError("this NIE is ego-exact (nie.ego_exact=true); pass camera_pose=(B, 4, 4) world-from-camera")
        mask_f = mask.to(keypoints.dtype)
        horizon = ego.horizon_of(camera_pose).to(keypoints.device)
        level = ego.levelling(horizon).to(keypoints.dtype)  # B,3,3 levelled-from-camera
        levelled = torch.einsum("bij,bckj->bcki", level, keypoints) * mask_f[..., None, None]
        objects = self._predict_objects(levelled, mask_f, visual)  # B,C,A,K,3 in the levelled frame
        moved = torch.einsum("bji,bcakj->bcaki", level, objects)  # back to the camera frame
        weight = self.push_selection(levelled, mask.bool(), keypoints)  # B,C; slots in view only
        ahead = None if scene_points is None else ego.free_ahead(scene_points, camera_pose.to(keypoints.device))
        logit = self.refusal(levelled, mask.bool(), visual, horizon, ahead)  # B
        motion = ego.commanded_motion(horizon)  # B,A,4,4 float64
        still = torch.eye(4, dtype=motion.dtype, device=motion.device)
        ahead = int(Action.MoveAhead)
        motion[:, ahead] = torch.where((logit > 0)[:, None, None], still, motion[:, ahead])
        predicted = ego.apply(motion[:, None, :, None], keypoints[:, :, None])  # B,C,A,K,3
        push = PUSH_ACTIONS.to(keypoints.device)
        delta = (moved[:, :, push] - keypoints[:, :, None]) * weight[:, :, None, None, None]
        predicted[:, :, push] = predicted[:, :, push] + delta  # the camera does not move on a push
        return {
            "predicted": predicted * mask_f[:, :, None, None, None],
            "refusal_logit": logit,
            "push_weight": weight,
        }

    def _predict_objects(self, keypoints: torch.Tensor, mask: torch.Tensor, visual: torch.Tensor | None):
        """The configured predictor's keypoints after every action (the affine one's, or ``self.head``'s).
        The affine predictor treats each slot on its own, so it runs on the observed slots only
        (``observed_slots``) and scatters their predictions back."""
        if self.head is not None:
            return self.head(keypoints, mask, visual) * mask[:, :, None, None, None]
        b = keypoints.shape[0]
        slots, valid = observed_slots(mask.bool())  # B,M
        rows = torch.arange(b, device=slots.device)[:, None]
        seen = torch.where(valid[:, :, None, None], keypoints[rows, slots], 0.0)  # B,M,K,3; padding: zeros
        kp_feat = self.keypoint_embed(seen.flatten(2))  # B,M,E
        parts = [kp_feat, self.category_embed.weight, self.action_embed.weight]  # B,M,E / C,E / A,E
        if self.config.use_visual:
            if visual is None:
                raise UsageError("this NIE uses the visual feature; pass visual=(B, visual_dim)")
            parts.insert(0, visual)  # B,D
        # The first layer sees [visual | keypoints | category | action] for every (slot, action).
        # A linear map of a concatenation is the sum of maps of its parts, so each part goes
        # through its own columns of the weight once and the sums broadcast to (B,M,A):
        # the same numbers as concatenating B*M*A rows, about 100x fewer operations.
        first = self.affine[0]
        w = first.weight.split([p.shape[-1] for p in parts], dim=1)
        terms = [p @ wp.T for p, wp in zip(parts, w)]
        kp, cat, act = terms[-3:]
        per_slot = kp + cat[slots] + first.bias  # B,M,H
        if self.config.use_visual:
            per_slot = per_slot + terms[0][:, None]
        hidden = per_slot[:, :, None] + act[None, None]  # B,M,A,H
        matrices = self.affine[1:](hidden).reshape(b, slots.shape[1], NUM_ACTIONS, 3, 4)
        rot, trans = matrices[..., :3], matrices[..., 3]
        moved = torch.einsum("bmaij,bmkj->bmaki", rot, seen) + trans[:, :, :, None]
        predicted = moved.new_zeros(b, NUM_CATEGORIES, NUM_ACTIONS, NUM_KEYPOINTS, 3)
        predicted[rows, slots] = moved * valid[:, :, None, None, None]
        return predicted

    def encode(self, keypoints: torch.Tensor, predicted: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Centroids before/after -> attention over observed slots per action -> (B, A*summary_dim).

        For each action the slots' tokens [state before | state after | category]
        attend to each other (``self.attention``'s weights, multi-head) and the
        observed slots' outputs are averaged. Only observed slots take part, so
        the work is done on them alone: each row's observed slots are gathered
        first (``observed_slots``: M of them, the most any row has; a frame sees
        a few of the 20 categories). Two linear maps are applied where they cost
        least, with the same result as on the full (B*A, C, T) tokens: the input
        projection part by part (only the state after depends on the action),
        and the output projection after the average (it is linear).
        """
        b = keypoints.shape[0]
        slots, valid = observed_slots(mask.bool())  # B,M each
        m = slots.shape[1]
        rows = torch.arange(b, device=slots.device)[:, None]
        seen = torch.where(valid[:, :, None, None], keypoints[rows, slots], 0.0)  # B,M,K,3; padding: zeros
        s = self.state_encoder(seen.mean(dim=2))  # B,M,S
        s_a = self.state_encoder(predicted[rows, slots].mean(dim=3))  # B,M,A,S
        cat = self.category_embed.weight[slots]  # B,M,E
        att = self.attention
        w_s, w_sa, w_cat = att.in_proj_weight.split([s.shape[-1], s_a.shape[-1], cat.shape[-1]], dim=1)
        qkv = (s @ w_s.T + cat @ w_cat.T)[:, :, None] + s_a @ w_sa.T + att.in_proj_bias  # B,M,A,3T
        qkv = qkv.permute(0, 2, 1, 3).reshape(b * NUM_ACTIONS, m, -1)  # (B*A), M, 3T
        heads = att.num_heads
        q, k, v = (x.unflatten(-1, (heads, -1)).transpose(1, 2) for x in qkv.chunk(3, dim=-1))  # (B*A),H,M,T/H
        observed = valid[:, None].expand(-1, NUM_ACTIONS, -1).reshape(b * NUM_ACTIONS, m)
        # Attention needs at least one key: give empty scenes one dummy key, zeroed below.
        any_obs = observed.any(dim=1, keepdim=True)
        keys_ok = observed | ~any_obs
        attended = F.scaled_dot_product_attention(q, k, v, attn_mask=keys_ok[:, None, None, :])
        attended = attended.transpose(1, 2).flatten(2)  # (B*A), M, T
        weights = observed.float()
        pooled = (attended * weights[..., None]).sum(1) / weights.sum(1, keepdim=True).clamp(min=1.0)
        pooled = att.out_proj(pooled)  # = the average of the projected outputs when a slot is observed
        return self.summary(pooled).reshape(b, -1) * any_obs.reshape(b, NUM_ACTIONS)[:, :1]

    def forward(
        self, keypoints, mask, visual=None, camera_pose=None, scene_points=None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Returns (predicted keypoints (B,C,A,K,3), features (B, 640)); ``camera_pose`` and ``scene_points``
        as for ``predict``."""
        mask = mask.to(keypoints.dtype)
        predicted = self.predict(keypoints, mask, visual, camera_pose, scene_points)
        return predicted, self.encode(keypoints, predicted, mask.bool())


def observed_slots(mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """mask (B,C) -> (slots, valid), each (B,M): row b's observed category slots in order, padded
    with unobserved ones (``valid`` False) to M, the most observed in any row (at least 1)."""
    m = max(int(mask.sum(dim=1).max()), 1)
    slots = torch.argsort((~mask).to(torch.uint8), dim=1, stable=True)[:, :m]
    return slots, mask.gather(1, slots)


def nie_loss(
    predicted: torch.Tensor,
    target: torch.Tensor,
    mask: torch.Tensor,
    action: torch.Tensor,
    pushed_category: torch.Tensor,
    valid: torch.Tensor | None = None,
    average: str = "slot",
) -> tuple[torch.Tensor, torch.Tensor]:
    """L1 on the executed action's prediction, over the objects it concerns.

    predicted (B,C,A,K,3); target (B,C,K,3); mask (B,C) objects observed before
    the action; action (B,); pushed_category (B,) the pushed object's slot or
    -1 (for a push only that slot counts); valid (B,) False for transitions
    that cross an episode boundary (excluded). Returns (mean absolute error
    per coordinate, number of counted slots). Gradients reach only the
    executed action's outputs for the counted slots.

    ``average``: ``slot`` divides by the counted slots of the whole batch; ``transition`` (the paper's
    code) takes each transition's mean over its counted slots, then the mean over transitions, those
    with no counted slot counting 0.
    """
    b = predicted.shape[0]
    chosen = predicted[torch.arange(b, device=predicted.device), :, action]  # B,C,K,3
    counted = mask.bool().clone()
    is_push = torch.isin(action, PUSH_ACTIONS.to(action.device))
    push_slot = F.one_hot(pushed_category.clamp(min=0), NUM_CATEGORIES).bool()
    counted = torch.where(is_push[:, None], counted & push_slot & (pushed_category[:, None] >= 0), counted)
    if valid is not None:
        counted &= valid.bool()[:, None]
    n = counted.sum()
    err = (chosen - target).abs().sum(dim=(2, 3))  # B,C summed over keypoints and xyz
    if average == "transition":
        per = (err * counted).sum(dim=1) / counted.sum(dim=1).clamp(min=1)
        return per.mean() / (NUM_KEYPOINTS * 3), n
    loss = (err * counted).sum() / (n.clamp(min=1) * NUM_KEYPOINTS * 3)
    return loss, n
