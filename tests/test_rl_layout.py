"""The shape of rl/ and nie_models/: short functions, shared constants defined once."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAX_FUNCTION_LINES = 80


def modules(*packages):
    return [p for package in packages for p in sorted((ROOT / package).glob("*.py"))]


def test_no_function_in_rl_is_longer_than_80_lines():
    long = []
    for path in modules("rl"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({lines} lines)")
    assert not long, "functions over 80 lines: " + ", ".join(long)


def assignments(name: str, *packages) -> list[str]:
    """Where ``name`` is assigned at module level in those packages."""
    found = []
    for path in modules(*packages):
        for node in ast.parse(path.read_text()).body:
            targets = node.targets if isinstance(node, ast.Assign) else [getattr(node, "target", None)]
            if any(isinstance(t, ast.Name) and t.id == name for t in targets):
                found.append(str(path.relative_to(ROOT)))
    return found


@pytest.mark.parametrize(
    "name, home",
    [("NUM_CATEGORIES", []), ("NUM_KEYPOINTS", ["nie_models/keypoints.py"]), ("NUM_ACTIONS", ["nie_models/nie.py"])],
)
def test_shared_constants_are_defined_once(name, home):
    """NUM_CATEGORIES lives in sim.catalog; the keypoint count in nie_models.keypoints; the action count
    is len(sim.actions.Action)."""
    assert assignments(name, "rl", "nie_models") == home


def test_the_action_count_and_push_actions_come_from_sim_actions():
    from nie_models.nie import NUM_ACTIONS, PUSH_ACTIONS
    from sim.actions import PUSH_DIRECTIONS, Action

    assert NUM_ACTIONS == len(Action) and PUSH_ACTIONS.tolist() == [int(a) for a in PUSH_DIRECTIONS]
