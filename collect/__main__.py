"""``python -m collect --scenes kitchens [Hydra overrides]``.

``--scenes`` is sugar for the Hydra override ``scenes=...``; everything else is
plain Hydra (``workers=2 out=DIR resolution=128``, ``--cfg job``, ``-m`` with a
launcher). See conf/collect.yaml.
"""

from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig

from collect.config import resolved
from sim.config import CONF_DIR


def _rewrite_argv(argv: list[str]) -> list[str]:
    """Turn ``--scenes X`` / ``--scenes=X`` into the override ``scenes=X``."""
    out, i = [], 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--scenes":
            if i + 1 >= len(argv):
                raise SystemExit("error: --scenes needs a value, e.g. --scenes kitchens")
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
    from collect.run import ConfigMismatch, collect

    try:
        collect(resolved(cfg))
    except (ValueError, ConfigMismatch) as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    sys.argv = [sys.argv[0], *_rewrite_argv(sys.argv[1:])]
    main()
