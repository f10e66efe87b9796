"""The RL configs: every setting has exactly one default (in a dataclass), the YAML files compose;
task, model and nie are config groups, and +nie=... never changes a model's alpha."""

import dataclasses

import pytest
from conftest import raw_yaml, setting_defaults, yaml_leaves
from omegaconf import MISSING, OmegaConf

import rl.config  # noqa: F401  (registers the schemas)
from cli import CONF_DIR, UsageError, compose
from nie_models import zoo
from nie_models.nie import NIEConfig
from nie_models.zoo import ZooModel
from report.tables import row_label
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
    methods = ([], ["+nie=pretrained"], ["+nie=finetuned"], ["+nie=scratch"], ["model=nie_alpha10", "+nie=scratch"])
    assert [row_label(record_of(m)) for m in methods] == [  # docs/design.md's names of the NIE variants
        "PPO",
        "NIE (pretrained, frozen)",
        "NIE (pretrained, fine-tuned)",
        "NIE (joint)",
        "NIE 10xL (joint)",
    ]
    # another engine of the dynamics benchmark: the record says which the policy used
    relational = record_of(["+nie=pretrained"]) | {"engine": "relational"}
    assert row_label(relational) == "NIE (pretrained, frozen; relational engine)"


def record_of(overrides: list[str], **fields) -> dict:
    """A suite record as rl.suite makes it, as far as the row's name goes: the run's resolved config."""
    config = OmegaConf.to_container(compose("rl_train", overrides), resolve=True)
    return {"method": "any-folder-name", "config": config} | fields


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


def test_rows_are_named_by_the_suites_labels_or_by_what_the_records_hold():
    """No row name comes from a folder's name: a suite's labels: first, else the record's fields."""
    detached = record_of(["+nie=scratch", "model=nie_detached"], method="nie-detached", suite="obsnav_diagnosis")
    assert row_label(detached) == "NIE, summary detached"  # conf/suite/obsnav_diagnosis.yaml's labels:
    assert row_label(detached | {"suite": None}) == "NIE, summary detached (joint)"  # the fields alone
    assert row_label(record_of(["+nie=thawed"])) == "NIE (pretrained, frozen then joint)"
    assert row_label(record_of(["+nie=thawed"], label="mine")) == "mine"  # the label a record holds
    cost = record_of(["task.rewards.failed_end=-1.0"])
    assert row_label(cost) == "PPO (failed_end=-1)" != row_label(record_of([]))  # not two "PPO" rows
    assert row_label(record_of(["init_from=runs/a/policy.pt"])) == "PPO (from runs/a/policy.pt)"
    assert row_label(record_of(["task=objplace", "task.rewards.step=-0.01"])) == "PPO (step=-0.01)"
    assert row_label({"method": "random", "config": {"policy": "random"}}) == "Random policy"


def test_a_row_pools_only_records_made_alike():
    from report.tables import check_rows, row_labels

    a = record_of([], suite="s", test={"episodes_file": "t.jsonl"})
    b = record_of(["total_steps=40000"], suite="s", test={"episodes_file": "t.jsonl"})
    with pytest.raises(UsageError, match=r"records of rgbd differ in budget \(total_steps\)"):
        check_rows({"rgbd": [a, b]})
    with pytest.raises(UsageError, match="records of rgbd differ in suite"):
        check_rows({"rgbd": [a, a | {"suite": "other"}]})
    check_rows({"rgbd": [a, a]})
    with pytest.raises(UsageError, match="two methods would share the row 'PPO'"):
        row_labels({"rgbd": [a], "rgbd-copy": [a]})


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
