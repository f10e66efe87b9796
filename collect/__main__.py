"""``python -m collect scenes=kitchens [Hydra overrides]``.

Plain Hydra (``workers=2 out=DIR resolution=128``, ``--cfg job``, ``-m`` with a
launcher); see conf/collect.yaml and docs/settings.md. A comma list of scenes
is one selection (``scenes=living_rooms,bedrooms``), not a sweep, unless ``-m``
is given. ``--scenes kitchens``, the spelling of the project's brief, is the
same as ``scenes=kitchens``.
"""

from __future__ import annotations

from cli import fail, hydra_command
from collect.config import CollectConfig  # (importing it registers the schema conf/collect.yaml composes)


def _rewrite_argv(argv: list[str]) -> list[str]:
    """``--scenes X`` / ``--scenes=X`` as the override ``scenes=X``; a comma list quoted: one value, not a sweep."""
    multirun = any(a in ("-m", "--multirun") for a in argv)
    out, i = [], 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--scenes":
            if i + 1 >= len(argv):
                fail("--scenes needs a value, e.g. scenes=kitchens")
            arg, i = f"--scenes={argv[i + 1]}", i + 1
        if arg.startswith("--scenes="):  # as it always was: one selection, -m or not
            arg = "scenes='" + arg.partition("=")[2] + "'"
        elif arg.startswith("scenes=") and not multirun:
            value = arg.partition("=")[2]
            if "," in value and value[:1] not in ("'", '"', "["):
                arg = f"scenes='{value}'"
        out.append(arg)
        i += 1
    # Hydra wants its flags before the overrides; let -m go anywhere.
    flags = [a for a in out if a in ("-m", "--multirun")]
    return flags + [a for a in out if a not in flags]


def _collect(config: CollectConfig) -> None:
    from collect.run import collect

    collect(config)  # bad settings (refused when the config was made), another dataset in out, a full disk


main = hydra_command("collect", _collect, rewrite_argv=_rewrite_argv, typed=True)

if __name__ == "__main__":
    main()
