"""The collect config: Hydra resolvers it uses, and composing it outside the CLI."""

from __future__ import annotations

import re

from omegaconf import OmegaConf

from sim.config import compose, world_config_from


def _slug(text) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "+", str(text)).strip("+")


OmegaConf.register_new_resolver("slug", _slug, replace=True)
OmegaConf.register_new_resolver("basename", lambda p: __import__("pathlib").Path(str(p)).name, replace=True)
OmegaConf.register_new_resolver("split_suffix", lambda s: f"_{s}" if s else "", replace=True)


def resolved(cfg) -> dict:
    """A plain, resolved dict of a collect config, with the world settings validated."""
    config = OmegaConf.to_container(cfg, resolve=True)
    world_config_from(config["world"])
    return config


def collect_config(overrides: list[str] = ()) -> dict:
    """conf/collect.yaml with Hydra overrides, resolved (for scripts and tests)."""
    return resolved(compose("collect", overrides))
