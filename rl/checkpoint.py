"""One file format for a run's policy: ``policy.pt`` (the final one) and ``checkpoint.pt`` (resumable).

Both hold the format tag, the run's resolved config, the policy's config
(all ``ActorCritic`` needs to be rebuilt, without the zoo or a NIE file) and
its weights; ``checkpoint.pt`` adds ``training``: the optimizer's state, the
update and step reached, and the minibatch generator's state. Files rl.train
writes also hold ``wall``: the training's wall seconds to that point, summed over
the invocations that made it, how many there were, the platforms they ran on and the code
(``rl.train.Run.wall``). ``rl.eval``
reads either; ``rl.train`` resumes from ``checkpoint.pt``. Files are written to
a temporary name and renamed, so a kill never leaves a broken one.
"""

from __future__ import annotations

from pathlib import Path

import torch

from cli import MissingInput, UsageError
from data.torch_file import load_torch_file
from nie_models.policy import ActorCritic, PolicyConfig

FORMAT = "pushnav-policy-1"
FILES = ("policy.pt", "checkpoint.pt")  # what rl.eval looks for in a run, in this order


def save(
    path: Path,
    policy: ActorCritic,
    config,
    training: dict | None = None,
    wall: dict | None = None,
    reached: dict | None = None,
) -> None:
    """``config``: the run's TrainConfig (kept as its plain dict, so that any later code reads it) or dict.
    ``reached``: the update and env steps of the weights (policy.pt's; a checkpoint's are in ``training``)."""
    from dataclasses import asdict, is_dataclass

    from data.atomic import atomic_path

    config = asdict(config) if is_dataclass(config) else config
    blob = {"format": FORMAT, "config": config, "policy_config": policy.config.to_dict()}
    blob["policy"] = {k: v.cpu() for k, v in policy.state_dict().items()}  # loads on any device
    if training is not None:
        blob["training"] = training
    if wall is not None:
        blob["wall"] = wall
    if reached is not None:
        blob["reached"] = reached
    with atomic_path(path) as tmp:
        torch.save(blob, tmp)


def load(path: Path) -> dict:
    """A policy file's contents (tensors on the CPU); one line saying why where it is not one."""
    fix = (
        "delete it to start the run over (a resumed run needs an intact checkpoint.pt)"
        if Path(path).name == "checkpoint.pt"
        else "train it again with `python -m rl.train out=...`, or evaluate checkpoint.pt beside it"
    )
    blob = load_torch_file(path, fix)
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        found = blob.get("format", "none") if isinstance(blob, dict) else type(blob).__name__
        raise UsageError(f"{path}: not a {FORMAT} file (format {found}; written by an older rl.train?): train it again")
    return blob


def load_policy(path: Path, device: torch.device | str = "cpu") -> tuple[ActorCritic, dict]:
    """The policy a file holds, in eval mode on ``device``, and its run's config."""
    blob = load(path)
    return policy_of(blob, device), blob["config"]


def policy_of(blob: dict, device: torch.device | str = "cpu") -> ActorCritic:
    """The policy of a loaded policy file, in eval mode on ``device``."""
    policy = ActorCritic(PolicyConfig(**blob["policy_config"]))
    policy.load_state_dict(blob["policy"])
    return policy.to(device).eval()


def reached(blob: dict) -> dict:
    """The update and env steps a policy file's weights were kept at (None where the file does not say:
    a policy.pt from before rl.train recorded them)."""
    held = blob.get("reached") or blob.get("training") or {}
    return {"update": held.get("update"), "global_step": held.get("global_step")}


def policy_file(run: Path, rung: int | None = None) -> Path:
    """A run's final policy, or its latest checkpoint while it is still training; with ``rung``, the
    policy rl.train kept at that many env steps (``eval_at``)."""
    if rung is not None:
        path = run / "rungs" / f"step{rung}.pt"
        if not path.exists():
            kept = sorted(int(p.stem[4:]) for p in (run / "rungs").glob("step*.pt") if p.stem[4:].isdigit())
            raise MissingInput(
                f"rung={rung}: {run} kept no policy at {rung} steps (kept: {kept or 'none'}); "
                f"train it with eval_at=[{rung}]"
            )
        return path
    for name in FILES:
        if (run / name).exists():
            return run / name
    raise MissingInput(f"{run}: no {' or '.join(FILES)}; train with `python -m rl.train out={run}`")
