"""``python -m collect --scenes kitchens [Hydra overrides]``.

``--scenes`` is sugar for the Hydra override ``scenes=...``; everything else is
plain Hydra (``workers=2 out=DIR resolution=128``, ``--cfg job``, ``-m`` with a
launcher). See conf/collect.yaml.
"""

from __future__ import annotations

import os
import sys

import hydra
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigAttributeError, ConfigKeyError, OmegaConfBaseException

from collect.config import EPISODE_KEYS, KEYS, POLICY_KEYS, resolved
from sim.actions import Action
from sim.config import CONF_DIR, WorldConfig

ACTIONS = tuple(Action.__members__)


def _fail(message: str) -> None:
    """Every bad input ends here: one line on stderr, exit status 2."""
    lines = [line.strip() for line in str(message).splitlines() if line.strip()]
    print(f"error: {'; '.join(lines)}", file=sys.stderr)
    sys.exit(2)


def _rewrite_argv(argv: list[str]) -> list[str]:
    """Turn ``--scenes X`` / ``--scenes=X`` into the override ``scenes=X``."""
    out, i = [], 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--scenes":
            if i + 1 >= len(argv):
                _fail("--scenes needs a value, e.g. --scenes kitchens")
            out.append(f"scenes='{argv[i + 1]}'")  # quoted: a comma list is one value, not a sweep
            i += 2
            continue
        if arg.startswith("--scenes="):
            arg = "scenes='" + arg.split("=", 1)[1] + "'"
        out.append(arg)
        i += 1
    # Hydra wants its flags before the overrides; let -m go anywhere.
    flags = [a for a in out if a in ("-m", "--multirun")]
    return flags + [a for a in out if a not in flags]


@hydra.main(config_path=str(CONF_DIR), config_name="collect", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from collect.run import collect

    try:
        collect(resolved(cfg))
    except ValueError as err:  # bad settings, another dataset in out, a full disk: all say what to do
        _fail(str(err))


def _valid_keys(parent: str) -> tuple[str, ...]:
    groups = {"": KEYS, "episode": EPISODE_KEYS, "episode.policy": POLICY_KEYS, "episode.policy.weights": ACTIONS}
    if parent in groups:
        return groups[parent]
    if parent.split(".")[0] == "world":
        node = OmegaConf.structured(WorldConfig)
        for part in parent.split(".")[1:]:
            node = node.get(part) if OmegaConf.is_dict(node) else None
        return tuple(node.keys()) if OmegaConf.is_dict(node) else ()
    return ()


def _hydra_message(err: Exception) -> str:
    """Hydra's own errors (an unknown key, override syntax, a missing config) in one line."""
    cause = err.__cause__
    if isinstance(cause, (ConfigAttributeError, ConfigKeyError)) and cause.full_key:
        parent = cause.full_key.rpartition(".")[0]
        valid = _valid_keys(parent)
        listed = f"; valid settings here: {', '.join(valid)}" if valid else ""
        return f"unknown setting {cause.full_key}{listed}"
    lines = [line.strip() for line in str(err).split("Config search path")[0].splitlines()]
    lines = [line for line in lines if line.strip("^ ")]  # drop the caret under the bad character
    return " ".join(line if line.endswith(":") else line + ";" for line in lines).rstrip(";")


def run() -> None:
    # Hydra prints its own errors over several lines and exits 1; told to raise
    # them instead, it lets us say them in one line (unless the user asked for them).
    wants_trace = os.environ.get("HYDRA_FULL_ERROR") == "1"
    os.environ["HYDRA_FULL_ERROR"] = "1"
    sys.argv = [sys.argv[0], *_rewrite_argv(sys.argv[1:])]
    try:
        main()
    except (HydraException, OmegaConfBaseException) as err:
        if wants_trace:
            raise
        _fail(_hydra_message(err))


if __name__ == "__main__":
    run()
