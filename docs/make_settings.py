"""Write docs/settings.md: every command's settings, default and meaning, from the dataclasses themselves.

    python docs/make_settings.py          # rewrite docs/settings.md
    python docs/make_settings.py --check  # exit 1 if it is stale (tests/test_settings_doc.py does this)

A setting's meaning is the comment on its line in the dataclass (or the comment lines right above
it), so the reference cannot drift from the code: change a default or a comment, rerun this.
"""

from __future__ import annotations

import ast
import inspect
import sys
import textwrap
from dataclasses import MISSING, fields, is_dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path = [str(ROOT)] + [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

OUT = ROOT / "docs" / "settings.md"
# composed by Hydra with config groups (a "???" is a group file's); the others read key=value with cli.args
HYDRA_COMMANDS = {
    f"python -m {c}"
    for c in ("collect", "train_nie", "train_seg", "rl.episodes", "rl.train", "rl.eval", "rl.suite", "sim.show")
}


def commands() -> list[tuple[str, type]]:
    from collect.config import CollectConfig
    from data.convert import ConvertConfig
    from data.inspect import InspectConfig
    from data.validate import ValidateConfig
    from report.command import ReportConfig
    from rl.config import EpisodesConfig, EvalConfig, SuiteConfig, TrainConfig
    from sim.config import ShowConfig
    from train_nie.config import TrainNIEConfig
    from train_seg.bench import SegBenchConfig
    from train_seg.config import TrainSegConfig
    from train_seg.evaluate import EvaluateConfig

    return [
        ("python -m collect", CollectConfig),
        ("python -m train_nie", TrainNIEConfig),
        ("python -m train_seg", TrainSegConfig),
        ("python -m rl.episodes", EpisodesConfig),
        ("python -m rl.train", TrainConfig),
        ("python -m rl.eval", EvalConfig),
        ("python -m rl.suite", SuiteConfig),
        ("python -m report", ReportConfig),
        ("python -m data.inspect", InspectConfig),
        ("python -m data.validate", ValidateConfig),
        ("python -m data.convert", ConvertConfig),
        ("python -m train_seg.evaluate", EvaluateConfig),
        ("python -m train_seg.bench", SegBenchConfig),
        ("python -m sim.show", ShowConfig),
    ]


def comments(cls: type) -> dict[str, str]:
    """{field: its comment}, from the sources of the class and the dataclasses it inherits from."""
    out = {}
    for base in reversed(cls.__mro__):
        if is_dataclass(base):
            out |= {k: v for k, v in own_comments(base).items() if v or k not in out}
    return out


def own_comments(cls: type) -> dict[str, str]:
    """{field: its comment} from the class's own source: the comment on the field's line, and the
    comment lines right above it."""
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    lines = source.splitlines()
    out = {}
    for node in ast.parse(source).body[0].body:
        if not isinstance(node, ast.AnnAssign) or not isinstance(node.target, ast.Name):
            continue
        line = lines[node.lineno - 1]
        text = line.split("  # ", 1)[1].strip() if "  # " in line else ""
        above, k = [], node.lineno - 2
        while k >= 0 and lines[k].strip().startswith("#"):
            above.insert(0, lines[k].strip().lstrip("#").strip())
            k -= 1
        out[node.target.id] = " ".join([*above, text]).strip()
    return out


_SMALL = False  # rendering a command that reads key=value without Hydra (cli.args.settings): no groups


def default_of(f) -> str:
    if f.default is not MISSING:
        value = f.default
    elif f.default_factory is not MISSING:
        value = f.default_factory()
        if is_dataclass(value):
            return ""
    else:
        return "(required)"
    if value == "???":  # omegaconf's MISSING: a Hydra command's group file gives it, else the user must
        return "(required)" if _SMALL else "(from its group's file)"
    text = repr(value) if not isinstance(value, str) else value
    return f"`{text}`" if text != "" else '`""`'


def rows(cls: type, prefix: str = "", command: type | None = None) -> list[str]:
    from cli.checks import RANGES

    out = []
    notes = comments(cls)
    for f in fields(cls):
        name = f"{prefix}{f.name}"
        nested = f.default_factory() if f.default_factory is not MISSING else None
        if is_dataclass(nested):
            out.append(f"| `{name}.*` | | {notes.get(f.name, '') or type(nested).__name__} |")
            out += rows(type(nested), f"{name}.", command or cls)
            continue
        meaning = notes.get(f.name, "").replace("|", "\\|")
        valid = RANGES.get((cls.__name__, name)) or RANGES.get(((command or cls).__name__, name))
        if valid:  # what the dataclass's own check lets through (cli.checks notes it as it runs)
            meaning = f"{meaning.rstrip('.')}; valid: {valid}" if meaning else f"valid: {valid}"
        out.append(f"| `{name}` | {default_of(f)} | {meaning} |")
    return out


def check_defaults() -> None:
    """Make every command's default config, so that each check runs once and notes its range."""
    from omegaconf import OmegaConf

    from cli import compose

    for config in ("collect", "train_nie", "train_seg", "episodes", "rl_train", "rl_eval", "eval_nie"):
        OmegaConf.to_object(compose(config))
    OmegaConf.to_object(compose("dynamics_benchmark"))


def render() -> str:
    parts = [
        "# Settings",
        "",
        "Every setting of every command, with its default and what it means: generated from the",
        "dataclasses by `python docs/make_settings.py` (a test fails when this page is stale). Give any",
        "of them as a Hydra override, `key=value` (nested: `ppo.lr=1e-4`, `world.camera.fov_deg=60`).",
        "Config groups pick a whole set: `task=obsnav|objplace`, `model=<zoo name>`, `ppo=default|paper`,",
        "`+nie=pretrained|finetuned|scratch|thawed`, `suite=<conf/suite name>`. Every command takes",
        "`key=value` only: an old form (`data.inspect DIR`, `--out X`) is refused in one line giving the",
        "new one.",
        "",
        'Each setting\'s range ("valid: ...") is what its dataclass checks when the config is made',
        "(`__post_init__`, `cli.checks`), before a command writes anything: a value outside it is one line",
        "naming it. Relations checked beside the ranges: `rl.train`'s `ppo.num_minibatches` <= `num_envs`",
        "(a minibatch is a group of envs), `total_steps` >= one rollout (`ppo.rollout` x `num_envs`),",
        "`eval_at` within `total_steps`; the world's `actions.move_m` = `grid_m`, `camera.near_m` <",
        "`camera.far_m`, `agent.start_horizon_deg` within the horizon limits; `collect`'s",
        "`episode.objects_min` <= `episode.objects_max`; a `model.nie_config.*` beside a loaded engine of",
        "another shape is refused (the engine keeps its own). `force=true` (`rl.eval`, `rl.episodes`,",
        "`train_nie`, `train_seg`) writes over a file made by another kind of run or with other settings.",
        "",
    ]
    global _SMALL
    listed = commands()
    check_defaults()
    for command, cls in listed:
        _SMALL = command not in HYDRA_COMMANDS
        parts += [f"## `{command}`", "", f"`{cls.__module__}.{cls.__name__}`", ""]
        parts += ["| setting | default | meaning |", "|---|---|---|", *rows(cls), ""]
    return "\n".join(parts)


def main() -> int:
    text = render()
    if "--check" in sys.argv:
        if not OUT.exists() or OUT.read_text() != text:
            print(f"{OUT} is stale: run `python docs/make_settings.py`", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
