"""Recurrent PPO, CleanRL-style: GAE and the update over a collected :class:`~rl.rollout.Rollout`.

Sequences stay whole: a minibatch is a group of environments with all their
T steps, replayed through the GRU from the state it had at the start of the
rollout, with the memory reset wherever an episode started. The NIE loss
(alpha * L_NIE) and the CPC|A loss join the PPO loss when the model has them.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np
import torch
import torch.distributed as dist
from torch.distributions import Categorical

from cli import UsageError, checks
from nie_models.nie import nie_loss
from nie_models.policy import ActorCritic
from rl.rollout import Rollout
from sim.actions import Action

ADVANTAGE_NORMS = ("minibatch", "rollout")
NIE_AVERAGES = ("slot", "transition")


@dataclass
class PPOConfig:
    """PPO's settings. The defaults are the recipe every record before ``ppo=paper`` was made with;
    ``ppo=paper`` (conf/ppo/paper.yaml) sets the paper's public code where it differs, each departure
    a setting of its own. The paper's 80 envs and 10M steps are rl.train settings."""

    rollout: int = 30
    epochs: int = 3
    num_minibatches: int = 2  # groups of envs; sequences stay whole (paper: 1 of 80 envs)
    clip: float = 0.1
    value_coef: float = 0.5
    entropy_coef: float = 0.01
    lr: float = 3e-4  # decays linearly to 0 over lr_horizon
    # env steps over which lr decays to 0; null: the run's own total_steps (paper: 10M, so at CPU
    # budgets nearly constant, and the first updates of a long run are a short run's)
    lr_horizon: int | None = None
    adam_eps: float = 1e-5  # paper: 1e-8
    advantage_norm: str = "minibatch"  # minibatch | rollout (paper: over the whole rollout)
    value_clip: float | None = None  # clip the value change per update to +-this (paper: 0.1); null: none
    # L_NIE's average: slot (over the counted object slots of the minibatch) | transition (paper: each
    # transition's mean over its slots, transitions without an observed object counting 0)
    nie_average: str = "slot"
    gamma: float = 0.99
    gae_lambda: float = 0.95
    max_grad_norm: float = 0.5
    # weight of the End term: a per-step binary cross-entropy on p(End), whose target is 1 where End
    # would succeed now (the object, ObjPlace, or the agent, ObsNav, within the success radius) and 0
    # elsewhere (the paper's code: YesNoImitation with an End-only expert, weight 1, in every ObjPlace
    # config and none of ObsNav's). 0: no such term. null: the paper's code's choice for the task
    # (rl.config resolves it before a run starts: 1.0 on ObjPlace, 0 on ObsNav); ppo=paper sets null
    end_imitation: float | None = 0.0

    def __post_init__(self):
        # ranges (docs/settings.md gives each); minibatches <= envs and total_steps >= one rollout: rl.train's
        for key in ("rollout", "epochs", "num_minibatches"):
            checks.whole(f"ppo.{key}", getattr(self, key), 1)
        checks.number("ppo.clip", self.clip, 0, low_open=True)
        checks.number("ppo.lr", self.lr, 0, why=" (0 keeps the weights)")
        checks.number("ppo.gamma", self.gamma, 0, 1, low_open=True, why=" (the discount)")
        checks.number("ppo.gae_lambda", self.gae_lambda, 0, 1)
        checks.number("ppo.max_grad_norm", self.max_grad_norm, 0, low_open=True)
        for key in ("value_coef", "entropy_coef"):
            checks.number(f"ppo.{key}", getattr(self, key), 0)
        for key, valid in (
            ("advantage_norm", " \\| ".join(ADVANTAGE_NORMS)),
            ("nie_average", " \\| ".join(NIE_AVERAGES)),
        ):
            checks.note(f"ppo.{key}", valid)
        checks.note("ppo.lr_horizon", "an integer >= 1, or null")
        checks.note("ppo.value_clip", "> 0, or null")
        checks.note("ppo.adam_eps", "> 0")
        if self.advantage_norm not in ADVANTAGE_NORMS:
            raise UsageError(f"ppo.advantage_norm={self.advantage_norm!r}; valid: {', '.join(ADVANTAGE_NORMS)}")
        if self.nie_average not in NIE_AVERAGES:
            raise UsageError(f"ppo.nie_average={self.nie_average!r}; valid: {', '.join(NIE_AVERAGES)}")
        if self.lr_horizon is not None and self.lr_horizon < 1:
            raise UsageError(f"ppo.lr_horizon={self.lr_horizon!r}; must be a number of env steps >= 1, or null")
        if self.value_clip is not None and not self.value_clip > 0:
            raise UsageError(f"ppo.value_clip={self.value_clip!r}; must be > 0, or null for no clipping")
        if not self.adam_eps > 0:
            raise UsageError(f"ppo.adam_eps={self.adam_eps!r}; must be > 0")
        if self.end_imitation is not None and not self.end_imitation >= 0:
            raise UsageError(f"ppo.end_imitation={self.end_imitation!r}; must be a weight >= 0, or null (the task's)")


# the End term's weight in the paper's code, per task (ObjPlace's configs add YesNoImitation, ObsNav's don't)
PAPER_END_IMITATION = {"objplace": 1.0, "obsnav": 0.0}


def gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    dones: torch.Tensor,
    final_values: torch.Tensor,
    next_value: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and returns, (T, N) each.

    ``dones[t]``: the episode ended at step t (terminated or truncated), which
    cuts the bootstrap from the next step (another episode). ``final_values[t]``:
    V(final observation) where the episode was truncated by the step limit, 0
    elsewhere: a truncated episode still had a future, a terminated one had none.
    ``next_value``: V of the observation after the last step.
    """
    steps = rewards.shape[0]
    adv = torch.zeros_like(rewards)
    last = torch.zeros_like(next_value)
    for t in reversed(range(steps)):
        next_v = next_value if t == steps - 1 else values[t + 1]
        nonterminal = 1.0 - dones[t]
        delta = rewards[t] + gamma * next_v * nonterminal + gamma * final_values[t] - values[t]
        last = delta + gamma * lam * nonterminal * last
        adv[t] = last
    return adv, adv + values


def advantages(rollout: Rollout, cfg: PPOConfig) -> None:
    """GAE over a collected rollout: sets ``rollout.adv`` and ``rollout.returns`` (and, with
    ``advantage_norm=rollout``, normalises the advantages over the whole rollout; the returns are
    computed before, from the raw ones)."""
    rollout.adv, rollout.returns = gae(
        rollout.rewards,
        rollout.values,
        rollout.dones,
        rollout.final_values,
        rollout.next_value,
        cfg.gamma,
        cfg.gae_lambda,
    )
    if cfg.advantage_norm == "rollout":
        rollout.adv = normalised(rollout.adv)


def normalised(adv: torch.Tensor) -> torch.Tensor:
    return (adv - adv.mean()) / (adv.std() + 1e-8)


def minibatch(rollout: Rollout, envs: torch.Tensor) -> dict:
    """The whole sequences of some environments, flattened time-major to (T*b, ...)."""

    def flat(x):
        return x[:, envs].reshape(-1, *x.shape[2:])

    mb = {
        "obs": {k: flat(v) for k, v in rollout.obs.items()},
        "starts": rollout.starts[:, envs],
        "h0": rollout.h0[:, envs],
        "actions": flat(rollout.actions),
        "logprobs": flat(rollout.logprobs),
        "adv": flat(rollout.adv),
        "returns": flat(rollout.returns),
        "values": flat(rollout.values),
        "nie_features": None if rollout.nie_features is None else flat(rollout.nie_features),
    }
    if rollout.nie_target is not None:
        mb["nie_target"], mb["nie_pushed"] = flat(rollout.nie_target), flat(rollout.nie_pushed)
    if rollout.end_target is not None:
        mb["end_target"] = flat(rollout.end_target)
    return mb


def losses(model: ActorCritic, mb: dict, cfg: PPOConfig) -> dict:
    logits, values, _, aux = model(mb["obs"], mb["h0"], mb["starts"], mb.get("nie_features"))
    logits, values = logits.float(), values.float()  # the losses in float32, also under bf16 autocast
    dist_ = Categorical(logits=logits)
    logprob = dist_.log_prob(mb["actions"])
    ratio = (logprob - mb["logprobs"]).exp()
    adv = normalised(mb["adv"]) if cfg.advantage_norm == "minibatch" else mb["adv"]
    policy = torch.max(-adv * ratio, -adv * ratio.clamp(1 - cfg.clip, 1 + cfg.clip)).mean()
    value = value_loss(values, mb["values"], mb["returns"], cfg.value_clip)
    entropy = dist_.entropy().mean()
    out = {"policy": policy, "value": value, "entropy": entropy}
    total = policy + cfg.value_coef * value - cfg.entropy_coef * entropy
    alpha = model.config.nie_alpha
    if model.learns_nie and "nie_predicted" in aux and "nie_target" in mb:
        l_nie, _ = nie_loss(
            aux["nie_predicted"],
            mb["nie_target"],
            mb["obs"]["keypoint_mask"],
            mb["actions"],
            mb["nie_pushed"],
            average=cfg.nie_average,
        )
        out["nie"] = l_nie
        total = total + alpha * l_nie
    if model.config.cpca:
        out["cpca"] = model.cpca_loss(aux, mb["actions"], mb["starts"])
        total = total + model.config.cpca_weight * out["cpca"]
    if cfg.end_imitation and "end_target" in mb:
        out["end"] = end_imitation_loss(logits, mb["end_target"])
        total = total + cfg.end_imitation * out["end"]
    out["total"] = total
    with torch.no_grad():
        out["clipfrac"] = ((ratio - 1).abs() > cfg.clip).float().mean()
        out["approx_kl"] = ((ratio - 1) - (ratio.log())).mean()
    return out


def end_imitation_loss(logits: torch.Tensor, end_succeeds: torch.Tensor) -> torch.Tensor:
    """The End term: binary cross-entropy of p(End) against whether End would succeed at that step
    (1) or not (0), averaged over every step. log p(End) and log(1 - p(End)) both come from the logits
    (log-sum-exp over the other actions), so neither is taken of a rounded probability."""
    log_all = torch.logsumexp(logits, dim=-1)
    log_end = logits[..., Action.End] - log_all
    log_not_end = torch.logsumexp(torch.cat([logits[..., : Action.End], logits[..., Action.End + 1 :]], -1), -1)
    log_not_end = log_not_end - log_all
    y = end_succeeds.float()
    return -(y * log_end + (1 - y) * log_not_end).mean()


def value_loss(values, old_values, returns, clip: float | None) -> torch.Tensor:
    """0.5 * squared error; with ``clip``, the larger of it and that of the value moved at most ``clip``
    from the rollout's (PPO's clipped value loss, as the paper's code has it)."""
    loss = (values - returns).pow(2)
    if clip is not None:
        clipped = old_values + (values - old_values).clamp(-clip, clip)
        loss = torch.max(loss, (clipped - returns).pow(2))
    return 0.5 * loss.mean()


def autocast(device: torch.device, amp: str):
    """The learner's forward passes in bfloat16 with ``amp="bf16"``; float32 with ``"none"``."""
    if amp == "none":
        return contextlib.nullcontext()
    return torch.autocast(device_type=device.type, dtype=torch.bfloat16)


def update(
    model: ActorCritic,
    optimizer: torch.optim.Optimizer,
    rollout: Rollout,
    cfg: PPOConfig,
    rng: np.random.Generator,
    amp: str = "none",
    diagnose: bool = False,
) -> dict:
    """Epochs of minibatch updates over whole sequences; returns mean losses, the gradient norm before
    the clip and the clip factor. ``diagnose``: also :func:`gradient_diagnostics` on the first
    minibatch and :func:`adam_eps_share` after its step (neither changes what is learnt)."""
    n_mb = max(1, min(cfg.num_minibatches, rollout.N))
    stats: dict[str, list] = {}
    params = [p for p in model.parameters() if p.requires_grad]
    device = rollout.actions.device
    diagnostics = {}
    for _ in range(cfg.epochs):
        for envs in np.array_split(rng.permutation(rollout.N), n_mb):
            with autocast(device, amp):  # forward only: backward runs in the dtypes the forward chose
                out = losses(model, minibatch(rollout, torch.as_tensor(envs, device=device)), cfg)
            if diagnose and not diagnostics:
                diagnostics = gradient_diagnostics(model, out, cfg)
            optimizer.zero_grad()
            out["total"].backward()
            if dist.is_available() and dist.is_initialized():  # decentralised PPO: average gradients
                for p in params:
                    if p.grad is not None:
                        dist.all_reduce(p.grad)
                        p.grad /= dist.get_world_size()
            norm = torch.nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)
            out["grad_norm"], out["clip_factor"] = norm, (cfg.max_grad_norm / (norm + 1e-6)).clamp(max=1.0)
            optimizer.step()
            if diagnose and "adam_eps_share" not in diagnostics:
                diagnostics["adam_eps_share"] = adam_eps_share(optimizer)
            for k, v in out.items():
                stats.setdefault(k, []).append(v.detach())
    # one device-to-host copy per loss at the end, not a sync after every minibatch
    return {k: float(torch.stack(v).double().mean()) for k, v in stats.items()} | diagnostics


def gradient_diagnostics(model: ActorCritic, out: dict, cfg: PPOConfig) -> dict:
    """How the PPO loss and alpha * L_NIE pull on the shared visual encoder and on the engine: each
    term's gradient norm on each, and their cosine on the encoder. Computed apart from the update's
    own backward (``autograd.grad``, graph kept), so the update's gradients are exactly as without."""
    groups = {"encoder": [p for p in model.encoder.parameters() if p.requires_grad]}
    if model.nie is not None:
        groups["engine"] = [p for p in model.nie.parameters() if p.requires_grad]
    terms = {"ppo": out["policy"] + cfg.value_coef * out["value"] - cfg.entropy_coef * out["entropy"]}
    if "nie" in out:
        terms["nie"] = model.config.nie_alpha * out["nie"]
    flat_params = [p for group in groups.values() for p in group]
    grads = {}
    for name, term in terms.items():
        got = torch.autograd.grad(term, flat_params, retain_graph=True, allow_unused=True)
        got = [torch.zeros_like(p) if g is None else g for p, g in zip(flat_params, got)]
        k = 0
        for group, members in groups.items():
            grads[name, group] = torch.cat([g.flatten() for g in got[k : k + len(members)]] or [torch.zeros(0)])
            k += len(members)
    result = {
        f"{name}_grad_{group}": float(g.norm()) if g.numel() else float("nan") for (name, group), g in grads.items()
    }
    if "nie" in terms and grads["ppo", "encoder"].numel():
        a, b = grads["ppo", "encoder"], grads["nie", "encoder"]
        result["grad_cosine_encoder"] = float(torch.dot(a, b) / (a.norm() * b.norm() + 1e-12))
    return result


def adam_eps_share(optimizer: torch.optim.Optimizer) -> float:
    """The share of parameters whose Adam step is dominated by eps: sqrt(v_hat) < eps."""
    small = total = 0
    for group in optimizer.param_groups:
        beta2, eps = group["betas"][1], group["eps"]
        for p in group["params"]:
            state = optimizer.state.get(p)
            if not state or "exp_avg_sq" not in state:
                continue
            v_hat = state["exp_avg_sq"] / (1 - beta2 ** float(state["step"]))
            small += int((v_hat.sqrt() < eps).sum())
            total += v_hat.numel()
    return small / total if total else float("nan")
