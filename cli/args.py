"""One grammar for every command: ``key=value`` settings, as Hydra's overrides are written.

The Hydra commands (``collect``, ``rl.train``, ...) get it from Hydra. The small ones (``report``,
``data.inspect``, ``sim.show``, ...) declare their settings as a dataclass and read them with
:func:`settings`: the same ``key=value`` words, types checked by OmegaConf, an unknown key named
with the valid ones. An argument written the old way (a positional path, ``--out X``, ``--force``)
is refused in one line that gives the command as it is written now (:func:`key_value_only`).
"""

from __future__ import annotations

import sys
from dataclasses import asdict, fields
from typing import TypeVar

from cli import UsageError, note_setting_paths

T = TypeVar("T")


def key_value_only(argv: list[str], command: str, positional: str | None = None) -> list[str]:
    """``argv`` if every argument is ``key=value``; else a UsageError giving the command rewritten so.

    ``positional``: the setting an old bare argument stood for (``dataset`` in ``data.inspect DIR``).
    ``-h``/``--help`` prints the module's usage (the first paragraph of its docstring) and exits 0.
    """
    if any(a in ("-h", "--help") for a in argv):
        main = sys.modules.get("__main__")  # under python -m, the command's module runs as __main__
        spec = getattr(main, "__spec__", None)
        ours = spec is not None and spec.name in (command, f"{command}.__main__") and main.__doc__
        print(main.__doc__.strip().split("\n\n")[0] if ours else f"python -m {command}")
        print("settings: key=value, each listed in docs/settings.md")
        sys.exit(0)
    rewritten, changed, i = [], False, 0
    while i < len(argv):
        arg = argv[i]
        if arg.startswith("--"):
            key, has_value, value = arg[2:].partition("=")
            key = key.replace("-", "_")
            if not has_value:  # --out X, or a bare switch (--force)
                following = argv[i + 1] if i + 1 < len(argv) else None
                if following is not None and not following.startswith("-") and "=" not in following:
                    value, i = following, i + 1
                else:
                    value = "true"
            rewritten.append(f"{key}={value}")
            changed = True
        elif "=" not in arg and positional is not None:
            rewritten.append(f"{positional}={arg}")
            changed = True
        elif "=" not in arg:
            raise UsageError(f"{arg!r}: python -m {command} takes key=value settings only (docs/settings.md)")
        else:
            rewritten.append(arg)
        i += 1
    if changed:
        raise UsageError(
            f"python -m {command} takes key=value settings only; write: python -m {command} {' '.join(rewritten)}"
        )
    return list(argv)


def settings(schema: type[T], argv: list[str] | None, command: str, positional: str | None = None) -> T:
    """The dataclass ``schema`` filled from ``key=value`` arguments (``sys.argv[1:]`` if None).

    Every bad input is one UsageError: an old-style argument (with the new form), an unknown key
    (with the valid ones), a value of the wrong type, a required setting left out.
    """
    from omegaconf import OmegaConf
    from omegaconf.errors import ConfigKeyError, MissingMandatoryValue, ValidationError

    argv = key_value_only(sys.argv[1:] if argv is None else list(argv), command, positional)
    valid = ", ".join(f.name for f in fields(schema))
    try:
        given = OmegaConf.from_dotlist(argv)
    except Exception as err:  # a value YAML cannot parse
        raise UsageError(f"python -m {command}: {str(err).splitlines()[0]}") from None
    try:
        merged = OmegaConf.merge(OmegaConf.structured(schema), given)
        result = OmegaConf.to_object(merged)
    except ConfigKeyError as err:
        raise UsageError(f"unknown setting {err.full_key or err.key}; valid settings here: {valid}") from None
    except MissingMandatoryValue as err:
        raise UsageError(f"python -m {command} needs {err.full_key}=...; settings: {valid}") from None
    except ValidationError as err:
        raise UsageError(f"{err.full_key}: {str(err).strip().splitlines()[0]}") from None
    note_setting_paths([asdict(result)])  # an OSError on one of them is the machine's, not a bug
    return result
