"""The RL configs: every setting has exactly one default (in a dataclass), the YAML files compose;
task, model and nie are config groups, and +nie=... never changes a model's alpha."""

import dataclasses

import pytest
from conftest import raw_yaml, setting_defaults, yaml_leaves
from omegaconf import MISSING, OmegaConf

import rl.config  # noqa: F401  (registers the schemas)
from cli import CONF_DIR, compose
from nie_models import zoo
from nie_models.nie import NIEConfig
from nie_models.zoo import ZooModel
from report.tables import method_label
from rl.config import NIESource
from rl.ppo import PPOConfig
from rl.tasks import TASKS, GenerationConfig, TaskConfig

GROUPS = {"model": ZooModel, "task": TaskConfig, "nie": NIESource}


@pytest.mark.parametrize("group", sorted(GROUPS))
def test_group_options_set_only_what_differs_from_the_default(group):
    settings = setting_defaults(GROUPS[group])
    for path in sorted((CONF_DIR / group).glob("*.yaml")):
        node = raw_yaml(path)
        node = node.get("nie", {}) if group == "nie" else node  # nie options are @package _global_
        copies = [(p, v) for p, v in yaml_leaves(node) if settings.get(p, MISSING) is not MISSING and settings[p] == v]
        assert not copies, f"{path.relative_to(CONF_DIR)} repeats the defaults {copies}"
        unknown = [p for p, _ in yaml_leaves(node) if p not in settings]
        assert not unknown, f"{path.relative_to(CONF_DIR)}: {unknown} are not settings of {GROUPS[group].__name__}"


def test_the_check_sees_a_copied_default():
    node = {"name": "x", "nie": True, "hidden": 512, "nie_config": {"use_visual": True, "heads": 8}}
    settings = setting_defaults(ZooModel)
    assert [p for p, v in yaml_leaves(node) if settings.get(p, MISSING) is not MISSING and settings[p] == v] == [
        "hidden",
        "nie_config.use_visual",
    ]


def test_composed_configs_hold_the_dataclass_defaults():
    train = OmegaConf.to_container(compose("rl_train"), resolve=True)
    assert train["ppo"] == dataclasses.asdict(PPOConfig())
    assert train["model"]["nie_config"] == dataclasses.asdict(NIEConfig())
    assert train["world"]["camera"]["resolution"] == train["resolution"] == 64
    episodes = OmegaConf.to_container(compose("episodes"), resolve=True)
    assert episodes["generation"] == dataclasses.asdict(GenerationConfig())
    assert GenerationConfig().max_obstacles == 6  # the README's episodes were made with 6
    assert episodes["out"] == "episodes/obsnav" and episodes["count"] is None  # None: the paper's count


def test_tasks_and_models_are_config_groups():
    assert sorted(p.stem for p in (CONF_DIR / "task").glob("*.yaml")) == sorted(TASKS)
    models = {p.stem: raw_yaml(p) for p in (CONF_DIR / "model").glob("*.yaml")}
    assert all(m["name"] == stem for stem, m in models.items())
    assert sorted(m["row"] for m in models.values()) == list(range(1, len(models) + 1))
    cfg = OmegaConf.to_container(compose("rl_train", ["task=objplace", "model=cpca"]), resolve=True)
    assert (
        cfg["task"]["name"] == "objplace"
        and cfg["model"]["cpca"]
        and cfg["episodes"] == "episodes/objplace/train.jsonl"
    )
    methods = ("rgbd", "nie-pretrained", "nie-finetuned", "nie-scratch", "nie_alpha10-scratch", "foo")
    methods += ("nie-pretrained-relational",)
    assert [method_label(m) for m in methods] == [  # docs/design.md's names of the NIE variants
        "PPO",
        "NIE (pretrained, frozen)",
        "NIE (pretrained, fine-tuned)",
        "NIE (joint)",
        "NIE 10xL (joint)",
        "foo",
        "NIE (pretrained, frozen; relational engine)",  # another engine of the dynamics benchmark
    ]


@pytest.mark.parametrize(
    "overrides, model, alpha",
    [
        (["+nie=scratch"], "nie", 3.0),
        (["+nie=pretrained"], "nie", 3.0),
        (["model=nie_alpha10", "+nie=scratch"], "nie_alpha10", 10.0),
        (["+nie=pretrained", "model=nie_alpha1"], "nie_alpha1", 1.0),
        (["model=nie_alpha10", "+nie=scratch", "model.nie_alpha=5"], "nie_alpha10", 5.0),
    ],
)
def test_nie_selects_the_nie_model_and_never_its_alpha(overrides, model, alpha):
    cfg = OmegaConf.to_container(compose("rl_train", overrides), resolve=True)
    assert cfg["model"]["name"] == model and cfg["model"]["nie_alpha"] == alpha
    assert "alpha" not in cfg["nie"]
    policy_config = zoo.model_config(cfg["model"], "obsnav", 40)
    assert policy_config.nie and policy_config.nie_alpha == alpha


@pytest.mark.parametrize("task, step, opened", [("obsnav", -0.01, 0.5), ("objplace", -0.002, 0.0)])
def test_reward_terms_are_the_tasks(task, step, opened):
    from rl.tasks import task_rewards

    cfg = OmegaConf.to_container(compose("rl_train", [f"task={task}"]), resolve=True)
    assert cfg["task"]["rewards"] == task_rewards(task)
    assert (cfg["task"]["rewards"]["step"], cfg["task"]["rewards"]["opened"]) == (step, opened)
    over = OmegaConf.to_container(compose("rl_train", [f"task={task}", "task.rewards.step=-1"]), resolve=True)
    assert over["task"]["rewards"]["step"] == -1


def test_the_diagnosis_variants_are_labelled_by_their_zoo_models():
    from report.tables import method_label

    assert method_label("nie-detached") == "NIE, summary detached"
    assert method_label("nie-own-encoder") == "NIE, own encoder"
    assert method_label("nie-thawed") == "NIE (pretrained, frozen then joint)"


def test_a_suites_own_variant_of_a_model_gets_a_row_name_of_its_own():
    from report.tables import method_label

    assert method_label("rgbd-failed-end") == "PPO (failed-end)" != method_label("rgbd")  # not two "PPO" rows
    assert method_label("nie-scratch-relational") == "NIE (joint; relational engine)"  # engines unchanged


@pytest.mark.parametrize(
    "overrides",
    [[], ["+nie=pretrained"], ["+nie=scratch", "model=nie_alpha10", "ppo=paper"], ["+nie=thawed", "eval_at=[3000]"]],
)
def test_rl_train_gets_its_typed_config_holding_exactly_what_the_dict_held(overrides):
    """rl.train works on a TrainConfig (cfg.ppo.lr); what it stores (checkpoints, records) is that
    config's dict, the same as Hydra's resolved dict, so every file keeps its meaning."""
    from rl.config import TrainConfig, as_train_config

    composed = compose("rl_train", overrides)
    typed = OmegaConf.to_object(composed)
    plain = OmegaConf.to_container(composed, resolve=True)
    assert isinstance(typed, TrainConfig) and isinstance(typed.ppo, PPOConfig) and isinstance(typed.model, ZooModel)
    assert dataclasses.asdict(typed) == plain
    assert as_train_config(plain) == typed  # a checkpoint's or a test's dict reads back to the same object
    assert typed.ppo.lr == plain["ppo"]["lr"] and (typed.nie is None) == ("nie" not in plain or plain["nie"] is None)


def test_a_dict_of_the_wrong_type_is_one_line():
    from cli import UsageError
    from rl.config import as_train_config

    plain = OmegaConf.to_container(compose("rl_train"), resolve=True)
    with pytest.raises(UsageError, match="num_envs"):
        as_train_config(plain | {"num_envs": "many"})
