"""Range checks for the settings' dataclasses: each validates its own fields in ``__post_init__``.

Every check raises :class:`cli.UsageError` with one line naming the setting (as a user writes it, dotted),
its value and what is valid, so a bad value is refused where it is declared, before any command writes.
A value still MISSING (``"???"``: a config group's file fills it in later) is not checked.
"""

from __future__ import annotations

import math
import sys
from dataclasses import is_dataclass

from cli import UsageError

MISSING = "???"

# (the dataclass, the setting as a user writes it) -> what is valid: noted by every check as it runs, so
# that docs/make_settings.py gives each setting's range from the checks themselves (made with the defaults)
RANGES: dict[tuple[str, str], str] = {}


def note(name: str, valid: str) -> None:
    """Note what is valid for ``name`` under the dataclass whose check runs (the nearest caller holding one
    as ``self``, ``cfg`` or ``config``)."""
    frame = sys._getframe(1)
    while frame is not None:
        for key in ("self", "cfg", "config"):
            held = frame.f_locals.get(key)
            if is_dataclass(held) and not isinstance(held, type):
                RANGES[(type(held).__name__, name)] = valid
                return
        frame = frame.f_back


def _given(value) -> bool:
    return value is not None and value != MISSING


def whole(name: str, value, low: int | None = None, high: int | None = None, null: bool = False, why: str = "") -> None:
    """An integer (not a bool) within [low, high]; None too where ``null``."""
    bounds = f" >= {low}" if low is not None else ""
    bounds = f" from {low} to {high}" if low is not None and high is not None else bounds
    valid = f"an integer{bounds}{', or null' if null else ''}"
    note(name, valid)
    if value == MISSING or (value is None and null):
        return
    if isinstance(value, bool) or not isinstance(value, int) or (low is not None and value < low):
        raise UsageError(f"{name}={value!r}; must be {valid}{why}")
    if high is not None and value > high:
        raise UsageError(f"{name}={value!r}; must be {valid}{why}")


def number(
    name: str,
    value,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    null: bool = False,
    why: str = "",
) -> None:
    """A finite number within its bounds (``low_open``: ``> low``, else ``>= low``; the same for ``high``)."""
    left = "(" if low_open else "["
    right = ")" if high_open else "]"
    if low is not None and high is not None:
        valid = f"in {left}{low:g}, {high:g}{right}"
    elif low is not None:
        valid = f"{'>' if low_open else '>='} {low:g}"
    elif high is not None:
        valid = f"{'<' if high_open else '<='} {high:g}"
    else:
        valid = "a finite number"
    note(name, f"{valid}{', or null' if null else ''}")
    if value == MISSING or (value is None and null):
        return
    message = f"{name}={value!r}; must be {valid}{', or null' if null else ''}{why}"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise UsageError(message)
    if low is not None and (value <= low if low_open else value < low):
        raise UsageError(message)
    if high is not None and (value >= high if high_open else value > high):
        raise UsageError(message)


def choice(name: str, value, choices) -> None:
    note(name, " \\| ".join(map(str, choices)))
    if _given(value) and value not in choices:
        raise UsageError(f"{name}={value!r}; valid: {', '.join(map(str, choices))}")


def seed(name: str, value) -> None:
    """Seeds go to torch, numpy and Python: 0 to 2**31 - 1 fits all of them."""
    note(name, f"an integer from 0 to {2**31 - 1}")
    if value == MISSING:
        return
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**31:
        raise UsageError(f"{name}={value!r}; must be an integer from 0 to {2**31 - 1}")


def threads(name: str, value) -> None:
    whole(name, value, 1, null=True)


def typed(schema: type, cfg, command: str):
    """``schema``'s dataclass from itself, from Hydra's DictConfig or from its plain dict (a test's, a
    script's), checked against the schema on the way (a wrong type or an unknown key is one line) and
    then by the dataclasses' own ``__post_init__``."""
    from omegaconf import DictConfig, OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    if isinstance(cfg, schema):
        return cfg
    node = cfg if isinstance(cfg, DictConfig) else OmegaConf.create(cfg)
    try:
        return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(schema), node))
    except OmegaConfBaseException as err:
        key = f"{err.full_key}: " if getattr(err, "full_key", None) else ""
        raise UsageError(f"{command} settings: {key}{str(err).strip().splitlines()[0]}") from None
