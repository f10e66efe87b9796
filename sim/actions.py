"""The paper's 10 actions, their names and aliases."""

from __future__ import annotations

from enum import IntEnum

from cli import UsageError


class Action(IntEnum):
    MoveAhead = 0
    RotateLeft = 1
    RotateRight = 2
    LookDown = 3
    LookUp = 4
    PushAhead = 5  # paper: Push
    PushBack = 6  # paper: Pull
    PushRight = 7  # paper: RightPush
    PushLeft = 8  # paper: LeftPush
    End = 9

    @property
    def is_push(self) -> bool:
        return self in PUSH_DIRECTIONS

    @classmethod
    def parse(cls, value: Action | int | str) -> Action:
        """An Action from itself, its index, its name or a paper alias."""
        if isinstance(value, Action):
            return value
        if isinstance(value, str):
            key = ALIASES.get(value, value)
            if key in cls.__members__:
                return cls[key]
        elif isinstance(value, int) and 0 <= value < len(cls):
            return cls(value)
        valid = ", ".join(f"{a.value}={a.name}" for a in cls)
        aliases = ", ".join(f"{k}->{v}" for k, v in ALIASES.items())
        raise UsageError(f"unknown action {value!r}; valid actions: {valid} (aliases: {aliases})")


ALIASES = {"Push": "PushAhead", "Pull": "PushBack", "RightPush": "PushRight", "LeftPush": "PushLeft"}
NAVIGATION_ACTIONS = (Action.MoveAhead, Action.RotateLeft, Action.RotateRight, Action.LookDown, Action.LookUp)

# Push direction in the agent frame: (forward, right) components.
PUSH_DIRECTIONS = {
    Action.PushAhead: (1.0, 0.0),
    Action.PushBack: (-1.0, 0.0),
    Action.PushRight: (0.0, 1.0),
    Action.PushLeft: (0.0, -1.0),
}
