"""The model zoo: every policy of the paper's tables by name, one file each in ``conf/model/``.

``conf/model/<name>.yaml`` is the Hydra config group ``model`` (``rl.train
model=cpca``): a name, the row label of the paper's tables, a line about it,
and the :class:`~nie_models.policy.ModelSettings` it changes. There is no other
list of models. ``python -m nie_models.zoo`` lists them and the checkpoints present.

``make_policy`` is the one policy factory (rl.train, rl.eval, tests, benches):
a zoo model for a task and image size, with ``+nie=...``'s engine loaded and
frozen when asked.
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass, fields, is_dataclass
from pathlib import Path

from omegaconf import MISSING, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from cli import CONF_DIR, UsageError
from nie_models.policy import ActorCritic, ModelSettings, PolicyConfig

MODEL_DIR = CONF_DIR / "model"
CHECKPOINTS = Path("checkpoints")


@dataclass
class ZooModel(ModelSettings):
    """The schema of ``conf/model/<name>.yaml`` (registered as ``schema/model`` for Hydra)."""

    name: str = MISSING  # the file's name
    label: str = MISSING  # its row in the paper's tables (python -m report)
    about: str = MISSING  # one line for the listing
    row: int = MISSING  # the row's place in the paper's tables


def model_names() -> list[str]:
    """The zoo's models, in the order of the paper's tables."""
    return [m.name for m in sorted((zoo_model(p.stem) for p in MODEL_DIR.glob("*.yaml")), key=lambda m: m.row)]


def zoo_model(model: str | dict) -> ZooModel:
    """A model by name (its conf/model file) or as composed by Hydra, checked against the schema."""
    if isinstance(model, str):
        path = MODEL_DIR / f"{model}.yaml"
        if not path.exists():
            valid = ", ".join(sorted(p.stem for p in MODEL_DIR.glob("*.yaml")))
            raise UsageError(f"unknown model {model!r}; the zoo has: {valid}")
        model = OmegaConf.to_container(OmegaConf.load(path))
    try:
        return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(ZooModel), model))
    except OmegaConfBaseException as err:
        raise UsageError(f"model {model.get('name', '?')}: {str(err).splitlines()[0]}") from None


def model_config(model: str | dict, task: str, resolution: int, **overrides) -> PolicyConfig:
    settings = zoo_model(model)
    kept = {f.name: getattr(settings, f.name) for f in fields(ModelSettings)}
    return PolicyConfig(**(kept | overrides), resolution=resolution, task=task)


def build(model: str | dict, task: str, resolution: int, **overrides) -> ActorCritic:
    return ActorCritic(model_config(model, task, resolution, **overrides))


def needs(config: ModelSettings) -> dict:
    """Which optional observations a model needs from the env."""
    return {"segmentation": config.segmentation, "keypoints": config.nie}


def make_policy(model: str | dict, task: str, resolution: int, nie: dict | None = None) -> ActorCritic:
    """The zoo's model; with ``nie`` (``+nie=...``'s settings) its engine loaded and, if asked, frozen."""
    config = model_config(model, task, resolution)
    if nie and not config.nie:
        raise UsageError(
            f"+nie=... needs a model with a NIE ({', '.join(n for n in model_names() if zoo_model(n).nie)}), "
            f"not model={zoo_model(model).name}"
        )
    if not (nie and nie.get("checkpoint")):
        return ActorCritic(config)
    from nie_models.checkpoint import load_nie

    engine, encoder, meta = load_nie(nie["checkpoint"])
    asked, default = zoo_model(model).nie_config, zoo_model(zoo_model(model).name).nie_config
    asked = asdict(asked) if is_dataclass(asked) else dict(asked)
    default = asdict(default) if is_dataclass(default) else dict(default)
    if differ := [k for k in asked if asked[k] != default.get(k) and asked[k] != meta["nie_config"].get(k)]:
        # the engine keeps the architecture it was trained with: a model.nie_config.* beside it would be dropped
        raise UsageError(
            f"model.nie_config.{differ[0]}={asked[differ[0]]!r}, but {nie['checkpoint']} holds an engine with "
            f"{differ[0]}={meta['nie_config'].get(differ[0])!r}, which it keeps: drop the setting, or train an "
            "engine of that shape"
        )
    if meta["resolution"] != resolution:
        raise UsageError(
            f"{nie['checkpoint']} was pretrained at {meta['resolution']} px; train with resolution={meta['resolution']}"
        )
    # the engine keeps the architecture and the encoder it was trained with
    config = model_config(
        model, task, resolution, nie_config=meta["nie_config"], nie_separate_encoder=encoder is not None
    )
    policy = ActorCritic(config)
    policy.nie.load_state_dict(engine.state_dict())
    if encoder is not None:
        policy.nie_encoder.load_state_dict(encoder.state_dict())
    if nie["freeze"]:
        for module in (policy.nie, policy.nie_encoder):
            if module is not None:
                module.requires_grad_(False)
    return policy


def main() -> int:
    found = sorted(CHECKPOINTS.rglob("*.pt")) if CHECKPOINTS.exists() else []
    print("models (python -m rl.train model=NAME; +nie=pretrained|scratch selects the NIE):")
    for name in model_names():
        print(f"  {name:<12} {zoo_model(name).about}")
    from nie_models.predictors import PREDICTORS

    print(
        "\nengines (python -m train_nie nie.predictor=NAME; +nie=pretrained loads any): affine (the paper's), "
        + ", ".join(PREDICTORS)
        + "; their leaderboard: python -m train_nie.benchmark"
    )
    print(f"\ncheckpoints under {CHECKPOINTS}/:" + ("" if found else " none yet"))
    for path in found:
        print(f"  {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
