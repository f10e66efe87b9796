"""``python -m collect --scenes kitchens [Hydra overrides]``.

``--scenes`` is sugar for the Hydra override ``scenes=...``; everything else is
plain Hydra (``workers=2 out=DIR resolution=128``, ``--cfg job``, ``-m`` with a
launcher). See conf/collect.yaml.
"""

from __future__ import annotations

import collect.config  # noqa: F401  (registers the schema conf/collect.yaml composes)
from cli import fail, hydra_command


def _rewrite_argv(argv: list[str]) -> list[str]:
    """Turn ``--scenes X`` / ``--scenes=X`` into the override ``scenes=X``."""
    out, i = [], 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--scenes":
            if i + 1 >= len(argv):
                fail("--scenes needs a value, e.g. --scenes kitchens")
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


def _collect(config: dict) -> None:
    from collect.config import validate
    from collect.run import collect

    collect(validate(config))  # bad settings, another dataset in out, a full disk: all say what to do


main = hydra_command("collect", _collect, rewrite_argv=_rewrite_argv)

if __name__ == "__main__":
    main()
