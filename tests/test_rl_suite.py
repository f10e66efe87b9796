"""rl.suite: a declared grid of runs trained, evaluated and recorded; finished runs skipped."""

import functools
import hashlib
import io
import json
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import constant_segmenter
from omegaconf import OmegaConf

from cli import CONF_DIR, UsageError, compose
from cli.platform_info import same_platform
from rl.suite import as_suite_config, cell_commands, check_joined, phase_name, plan, prepare, run_suite
from rl.suite import record_path as typed_record_path


def record_path(cfg, method, seed):
    return typed_record_path(as_suite_config(cfg), method, seed)


RES = 40


def suite_config(tmp_path, episodes_file, **overrides):
    cfg = OmegaConf.to_container(compose("rl_suite", [f"runs={tmp_path / 'runs'}", f"results={tmp_path / 'res'}"]))
    cfg["suite"] = {
        "name": "tiny",
        "task": "objplace",
        "seeds": [0, 1],
        "methods": {"rgbd": [], "cpca": ["model=cpca"]},
        "train": [f"episodes={episodes_file}", f"resolution={RES}", "vector=sync", "num_envs=2", "ppo.rollout=10"]
        + ["ppo.epochs=1", "total_steps=20", "max_episode_steps=15", "torch_threads=1", "progress=false"],
        "eval": [
            f"episodes={Path(episodes_file).with_name('test.jsonl')}",
            "count=2",
            "max_episode_steps=15",
            "videos=0",
        ],
        "prepare": {},
        "learned_seg": [],
        "segmenter": "checkpoints/seg/segmenter.pt",
    }
    return cfg | overrides


def test_plan_covers_the_grid_and_only_picks_a_part(tmp_path, episodes_file):
    suite = suite_config(tmp_path, episodes_file)["suite"]
    assert plan(suite, None) == [("rgbd", 0), ("rgbd", 1), ("cpca", 0), ("cpca", 1)]
    assert plan(suite, "cpca") == [("cpca", 0), ("cpca", 1)] and plan(suite, "rgbd/1") == [("rgbd", 1)]
    with pytest.raises(ValueError, match="valid: a method or one of rgbd/0, rgbd/1, cpca/0, cpca/1"):
        plan(suite, "nie/0")
    suite["method_seeds"] = {"cpca": [0]}  # fewer seeds for one method
    assert plan(suite, None) == [("rgbd", 0), ("rgbd", 1), ("cpca", 0)]
    with pytest.raises(ValueError, match="method_seeds names \\['nie'\\], not methods"):
        plan(suite | {"method_seeds": {"nie": [0]}}, None)
    cfg = suite_config(tmp_path, episodes_file)
    assert record_path(cfg, "cpca", 1) == tmp_path / "res" / "tiny" / "cpca" / "seed1.json"
    cfg["suite"]["records_in"] = "other"  # a suite that joins another's table
    assert record_path(cfg, "cpca", 1) == tmp_path / "res" / "other" / "cpca" / "seed1.json"


def test_a_run_is_trained_evaluated_and_recorded_once(tmp_path, episodes_file, capsys):
    cfg = suite_config(tmp_path, episodes_file, only="rgbd/1")
    train = cfg["suite"]["train"]
    train[train.index("total_steps=20")] = "total_steps=40"  # two updates, a rung after the first
    cfg["suite"]["eval_at"] = [20]
    [record] = run_suite(cfg)
    data = json.loads(record.read_text())
    assert record == record_path(cfg, "rgbd", 1) and data["method"] == "rgbd" and data["seed"] == 1
    assert data["config"]["seed"] == 1 and data["config"]["task"]["name"] == "objplace"
    assert len(data["episodes"]) == 2 == data["test"]["overall"]["episodes"]
    assert {"success", "spl", "fdt", "pushes", "objects_disturbed"} <= set(data["episodes"][0])
    assert data["curve"][-1]["global_step"] == 40 and data["code_version"].startswith("pushnav")
    import torch

    assert data["platform"]["torch"] == torch.__version__ and data["platform"]["cpu"]  # where it was made
    assert data["platform"]["torch_cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert data["platform"]["torch_threads"] == 1 == data["config"]["torch_threads"]  # the run's, not the suite's
    assert data["curve"][-1]["grad_norm"] > 0  # the diagnostics travel with the curve
    assert set(data["phases_s"]) == {"train", "eval", "eval_step20"}
    assert sum(data["phases_s"].values()) <= data["seconds"] + 0.2
    assert 0 < data["train_s"] <= data["phases_s"]["train"] and data["invocations"] == 1  # rl.train's own clock
    [trained_on] = data["train_platforms"]
    assert same_platform(trained_on, data["platform"])
    assert data["train_code_versions"] == [data["code_version"]]  # trained at the code that wrote the record
    # each rung: the step its policy was kept at, the training's seconds to it, its test
    assert [(r["rung"], r["global_step"]) for r in data["rungs"]] == [(20, 20), (40, 40)]
    assert 0 < data["rungs"][0]["train_s"] < data["rungs"][1]["train_s"] == data["train_s"]
    assert data["rungs"][1]["episodes"] == data["episodes"] and data["rungs"][0]["test"]["episodes"] == 2
    stamp = record.stat().st_mtime_ns
    run_suite(cfg)  # finished: skipped, the record untouched
    assert record.stat().st_mtime_ns == stamp and "1 recorded, 0 to run" in capsys.readouterr().out


class SlowStdout(io.StringIO):
    """A terminal slow enough that a thread gets to write between another's text and its newline."""

    def write(self, text):
        time.sleep(0.002)
        return super().write(text)


def test_a_dry_run_prints_every_command_and_record_on_a_line_of_its_own(tmp_path, episodes_file, monkeypatch):
    cfg = suite_config(tmp_path, episodes_file, dry_run=True, jobs=2)
    cfg["suite"] |= {"eval_at": [10], "seeds": list(range(10))}
    monkeypatch.setattr(sys, "stdout", out := SlowStdout())
    run_suite(cfg)  # the jobs' threads print their commands beside the main one printing what it would record
    lines = out.getvalue().splitlines()
    assert sum(line.startswith("python -m ") for line in lines) == 20 * 3  # per run: train, eval, at the rung
    assert all(line.count("python -m ") == line.startswith("python -m ") for line in lines)
    recorded = [line for line in lines if "would record" in line]
    assert len(recorded) == 20 and all(line.startswith("tiny: ") for line in recorded)
    assert not (tmp_path / "runs").exists() and not (tmp_path / "res").exists()  # it only says


SUITE_FILES = sorted(p.stem for p in (CONF_DIR / "suite").glob("*.yaml"))


@pytest.mark.parametrize("name", SUITE_FILES)
def test_every_declared_suite_composes_and_plans_its_commands(name, tmp_path, capsys):
    cfg = OmegaConf.to_container(
        compose("rl_suite", [f"suite={name}", "dry_run=true", f"runs={tmp_path}/runs", f"results={tmp_path}/res"])
    )
    suite = cfg["suite"]
    records = run_suite(cfg)  # says what it would run, runs nothing
    assert len(records) == len(plan(suite, None)) and not (tmp_path / "runs").exists()
    trains = [line for line in capsys.readouterr().out.splitlines() if line.startswith("python -m rl.train")]
    assert len(trains) == sum(m in suite["methods"] for m, _ in plan(suite, None))  # random, planners: untrained


def test_a_suite_that_joins_another_table_with_another_budget_or_test_is_refused():
    suite = OmegaConf.to_container(compose("rl_suite", ["suite=obsnav_ladder_failed_end"]))["suite"]
    check_joined(suite)  # as declared: the ladder's episodes, budget and rungs
    shorter = suite | {"train": [a.replace("total_steps=300000", "total_steps=100000") for a in suite["train"]]}
    with pytest.raises(UsageError, match="joins obsnav_ladder's table .* another train's episodes/ppo/total_steps"):
        check_joined(shorter)
    with pytest.raises(UsageError, match="another eval_at"):
        check_joined(suite | {"eval_at": [30000]})
    with pytest.raises(UsageError, match="records_in='nowhere' is no suite; valid: .*obsnav_ladder"):
        check_joined(suite | {"records_in": "nowhere"})


def test_each_command_of_a_run_is_timed_under_its_own_name():
    assert phase_name(["rl.train", "seed=0"]) == "train" and phase_name(["rl.eval", "run=r", "seed=0"]) == "eval"
    assert phase_name(["rl.eval", "run=r", "rung=30000"]) == "eval_step30000"
    assert phase_name(["rl.eval", "run=r", "segmentation=learned", "rung=5"]) == "eval_learned_seg_step5"


def test_the_random_baseline_is_tested_untrained_on_the_same_episodes(tmp_path, episodes_file):
    cfg = suite_config(tmp_path, episodes_file, only="random")
    cfg["suite"]["random_baseline"] = True
    assert plan(cfg["suite"], None)[-2:] == [("random", 0), ("random", 1)]
    [zero, one] = run_suite(cfg)
    first, second = json.loads(zero.read_text()), json.loads(one.read_text())
    assert first["config"]["policy"] == "random" and first["curve"] == []
    assert not (tmp_path / "runs" / "tiny" / "random" / "seed0" / "metrics.csv").exists()  # nothing trained
    ids = [e["episode_id"] for e in first["episodes"]]
    assert ids == [e["episode_id"] for e in second["episodes"]] and len(ids) == 2
    with pytest.raises(ValueError, match="say random_baseline: true"):
        plan(cfg["suite"] | {"methods": {"random": []}}, None)


def test_records_made_on_other_episodes_stop_the_suite_before_it_counts_them(tmp_path, episodes_file):
    """A record remembers the episode files it was made on: after they change (a new prepare: setting),
    the suite refuses to count it as done or run beside it, and says which record and how to go on."""
    import shutil

    mine = tmp_path / "eps"
    shutil.copytree(episodes_file.parent, mine)
    cfg = suite_config(tmp_path, mine / "train.jsonl", only="random/0")
    cfg["suite"]["random_baseline"] = True
    [record] = run_suite(cfg)
    # (the random policy trains on nothing: its record names the test episodes only)
    assert json.loads(record.read_text())["episodes_sha256"] == {
        str(mine / "test.jsonl"): hashlib.sha256((mine / "test.jsonl").read_bytes()).hexdigest()
    }
    original = (mine / "test.jsonl").read_text()
    (mine / "test.jsonl").write_text(original.splitlines(keepends=True)[0])  # the episodes regenerated
    with pytest.raises(
        ValueError,
        match=r"1 records were made on other episodes.*seed0.json \(.*test.jsonl "
        r"changed since\).*Delete \(or move\) them",
    ):
        run_suite(cfg)
    # a file rl.episodes regenerated says what made it (other code, or another machine, can give other bytes)
    meta = json.loads((mine / "test.json").read_text())
    machine = {"cpu": "Some CPU", "torch_cpu_capability": "AVX2"}
    made = {"code_version": "pushnav 0.1.0 git abc1234", "platform": machine}
    (mine / "test.json").write_text(json.dumps(meta | made))
    with pytest.raises(ValueError, match=r"test.jsonl: now made by pushnav 0.1.0 git abc1234 on Some CPU \(AVX2, "):
        run_suite(cfg)
    (mine / "test.jsonl").write_text(original)
    assert run_suite(cfg) == [record]  # the same episodes again: counted as done


def test_an_episode_file_made_with_other_settings_than_the_suite_gives_is_refused(tmp_path):
    """prepare: makes only missing files, so a file made with other generation settings (an older
    version of the suite) would be trained on silently: its .json says how it was made, and a
    setting that differs from the command's (or from the default, where the command gives none) stops
    the suite with both values."""
    path = tmp_path / "train.jsonl"
    path.write_text("")
    made = {"task": "objplace", "count": 200, "generation": {"min_distance_m": 0.3, "target_pushes": 1}}
    (tmp_path / "train.json").write_text(json.dumps(made))
    command = ["rl.episodes", "task=objplace", "count=200", "generation.min_distance_m=0.3", "workers=2"]
    suite = {"name": "tiny", "prepare": {str(path): [[*command, "generation.target_pushes=1"]]}}
    prepare(suite, dry_run=True)  # as made: nothing to say
    suite["prepare"][str(path)] = [command]  # target_pushes left to its default (null)
    with pytest.raises(
        ValueError,
        match=r"train.jsonl was made with other settings .*generation.target_pushes: "
        r"1 in the file, None in the command.*delete it",
    ):
        prepare(suite, dry_run=True)
    suite["prepare"][str(path)] = [[*command[:2], "count=250", *command[3:], "generation.target_pushes=1"]]
    with pytest.raises(ValueError, match="count: 200 in the file, 250 in the command"):
        prepare(suite, dry_run=True)


def test_a_failed_run_says_which_command_and_where_its_log_is(tmp_path, episodes_file):
    cfg = suite_config(tmp_path, episodes_file, only="rgbd/0")
    cfg["suite"]["methods"]["rgbd"] = ["model=nosuchmodel"]
    with pytest.raises(UsageError, match=r"python -m rl.train .*model=nosuchmodel.* failed \(see .*suite.log\)"):
        run_suite(cfg)
    assert not record_path(cfg, "rgbd", 0).exists()


def test_learned_seg_methods_are_tested_twice_and_their_records_hold_both(tmp_path, episodes_file):
    cfg = suite_config(tmp_path, episodes_file, only="rgbd_s/0")
    cfg["suite"]["methods"] = {"rgbd_s": ["model=rgbd_s"], "rgbd": []}
    cfg["suite"]["learned_seg"] = ["rgbd_s"]
    cfg["suite"]["segmenter"] = constant_segmenter(tmp_path / "seg.pt", category=None, resolution=RES)
    [record] = run_suite(cfg)
    data = json.loads(record.read_text())
    assert data["test_learned_seg"]["segmenter"] == cfg["suite"]["segmenter"]
    ground_truth, learned = data["episodes"], data["episodes_learned_seg"]
    assert [e["episode_id"] for e in learned] == [e["episode_id"] for e in ground_truth]  # the same episodes
    assert set(data["phases_s"]) == {"train", "eval", "eval_learned_seg"}  # each command timed
    cfg["suite"]["learned_seg"] = ["rgbd_s", "nie"]
    with pytest.raises(ValueError, match=r"learned_seg names \['nie'\], not methods"):
        run_suite(cfg)


def fake_episodes(successes: dict[str, list[float]]) -> list[dict]:
    return [
        {
            "scene": scene,
            "success": v,
            "spl": v / 2,
            "fdt": 1 - v,
            "pushes": 1.0,
            "objects_disturbed": 1,
            "displacement_m": 0.3,
        }
        for scene, values in successes.items()
        for v in values
    ]


FAKED = {
    "rgbd": [],
    "nie-scratch": ["+nie=scratch"],
    "nie-pretrained": ["+nie=pretrained"],
    "cpca": ["model=cpca"],
    "rgbd-from-d2": ["init_from=d2/rgbd/policy.pt"],
    "nie-pretrained-from-d2": ["+nie=pretrained", "init_from=d2/nie-pretrained/policy.pt"],
}


@functools.cache
def fake_config(method: str) -> str:
    """The config a record of ``method`` holds (what its row is named by), as JSON."""
    if method == "random":
        return json.dumps({"policy": "random", "task": {"name": "obsnav"}})
    return json.dumps(OmegaConf.to_container(compose("rl_train", FAKED[method]), resolve=True))


def fake_record(method: str, seed: int, successes: dict[str, list[float]]) -> dict:
    curve = [{"global_step": 0, "success": 0.0, "spl": 0.0}, {"global_step": 100, "success": 0.5, "spl": 0.2}]
    episodes = fake_episodes(successes)
    record = {"method": method, "seed": seed, "code_version": "pushnav test", "episodes": episodes, "curve": curve}
    return record | {"config": json.loads(fake_config(method))}


def test_records_make_a_table_with_intervals(tmp_path, monkeypatch):
    import report.results
    from report.results import load_records, score_matrix, summarise
    from report.tables import suite_report

    monkeypatch.setattr(report.results, "BOOTSTRAP_REPS", 300)  # the intervals' code, not their precision
    folder = tmp_path / "res" / "made_up"
    runs = {  # SR per scene and run, chosen so the means are known
        "rgbd": [{"a": [0, 0], "b": [0, 1]}, {"a": [0, 0], "b": [0, 0]}, {"a": [1, 0], "b": [0, 0]}],
        "nie-scratch": [{"a": [1, 1], "b": [1, 1]}, {"a": [1, 1], "b": [1, 0]}, {"a": [1, 1], "b": [1, 1]}],
    }
    for method, seeds in runs.items():
        for seed, successes in enumerate(seeds):
            (folder / method).mkdir(parents=True, exist_ok=True)
            record = fake_record(method, seed, successes)
            if (method, seed) == ("rgbd", 2):  # trained at an earlier commit than the one that wrote it
                record["train_code_versions"] = ["pushnav git 0000000"]
            if method == "nie-scratch":  # with learned masks, scene b fails throughout
                record["episodes_learned_seg"] = fake_episodes({"a": successes["a"], "b": [0, 0]})
                record["test_learned_seg"] = {"segmenter": "seg.pt"}
            (folder / method / f"seed{seed}.json").write_text(json.dumps(record))
    records = load_records(folder)
    np.testing.assert_allclose(score_matrix(records["rgbd"], "success"), [[0, 0.5], [0, 0], [0.5, 0]])
    summary = summarise(records)
    assert summarise(records) == summary  # rliable draws from numpy's global generator: seeded, so tables are stable
    mean, low, high = summary["nie-scratch"]["success_mean"]
    assert mean == pytest.approx(11 / 12) and low <= mean <= high <= 1
    assert summary["rgbd"]["success_mean"][0] == pytest.approx(2 / 12)
    assert summary["nie-scratch"]["success_p_improvement"][0] > 0.9  # every run beats every PPO run
    assert summary["nie-scratch"]["per_run_success"] == [1.0, 0.75, 1.0]
    text = suite_report(folder)
    assert "| PPO |" in text and "| NIE (joint) |" in text and "(baseline)" in text
    assert "Code: `pushnav git 0000000`, `pushnav test`." in text  # every code a row's runs were made at
    assert (folder / "curves.png").exists()
    written = json.loads((folder / "summary.json").read_text())
    assert written["methods"]["rgbd"]["runs"] == 3 and list(written["learned_masks"]) == ["nie-scratch"]
    learned = written["learned_masks"]["nie-scratch"]
    assert learned["success_ground_truth"][0] == pytest.approx(11 / 12)
    assert learned["success_learned"][0] == pytest.approx(6 / 12)  # scene a: 1, 1, 1; scene b: 0
    assert learned["success_drop"][0] == pytest.approx(5 / 12) and learned["success_drop"][1] > 0
    assert "learned masks" in text and "| NIE (joint) | 3 | 91.7" in text
    (comparison,) = written["comparisons"]  # the paper's comparisons the records allow: NIE vs PPO
    assert comparison["method"] == "nie-scratch" and comparison["versus"] == "rgbd"
    assert comparison["success_p_improvement"][1] > 0.5 and comparison["success_verdict"] == "better"
    assert "| NIE (joint) | PPO | " in text and "| better |" in text
    # the same pair, the same bootstrap: both tables give NIE-vs-PPO the same interval
    assert comparison["success_p_improvement"] == written["methods"]["nie-scratch"]["success_p_improvement"]
    from report.tables import readme_block, update_readme

    readme = tmp_path / "README.md"
    marks = "<!-- report results/made_up -->\nold table\n<!-- end report results/made_up -->"
    readme.write_text(f"# x\n{marks}\nrest\n")
    assert update_readme(readme, folder, text) and update_readme(readme, folder, text)  # twice: the same file
    assert readme_block(readme.read_text(), "made_up") == text and readme.read_text().endswith("rest\n")


def test_a_random_baseline_gets_a_row_and_every_method_is_compared_with_it(tmp_path, monkeypatch):
    import report.results
    from report.tables import suite_report

    monkeypatch.setattr(report.results, "BOOTSTRAP_REPS", 300)
    folder = tmp_path / "res" / "made_up"
    runs = {"random": [0, 0, 0], "rgbd": [0, 0, 0], "nie-scratch": [1, 1, 1], "nie-pretrained": [1, 1]}
    for method, seeds in runs.items():
        (folder / method).mkdir(parents=True)
        for seed, v in enumerate(seeds):
            record = fake_record(method, seed, {"a": [v, v], "b": [v, v]}) | (
                {"curve": []} if method == "random" else {}
            )
            (folder / method / f"seed{seed}.json").write_text(json.dumps(record))
    text = suite_report(folder)
    written = json.loads((folder / "summary.json").read_text())
    pairs = {(c["method"], c["versus"]): c["success_verdict"] for c in written["comparisons"]}
    assert pairs == {
        ("nie-pretrained", "rgbd"): "too few runs (2 vs 3)",  # however clear: 2 seeds are no interval
        ("nie-pretrained", "random"): "too few runs (2 vs 3)",
        ("nie-scratch", "rgbd"): "better",
        ("nie-scratch", "random"): "better",
        ("rgbd", "random"): "not resolved",
    }
    assert text.index("| Random policy |") < text.index("| PPO |") and "| PPO | Random policy |" in text
    assert (folder / "curves.png").exists()  # drawn from the trained methods' curves alone


def test_a_suite_with_only_its_random_baseline_so_far_gets_tables_and_no_empty_figure(tmp_path, monkeypatch):
    import report.results
    from report.tables import suite_report

    monkeypatch.setattr(report.results, "BOOTSTRAP_REPS", 300)
    folder = tmp_path / "res" / "started"
    (folder / "random").mkdir(parents=True)
    for seed in range(3):
        record = fake_record("random", seed, {"a": [0, 1], "b": [1, 0]}) | {"curve": []}
        (folder / "random" / f"seed{seed}.json").write_text(json.dumps(record))
    (folder / "curves.png").write_bytes(b"a figure of records since removed")
    text = suite_report(folder)
    assert "| Random policy | 3 × 4 | 50.0" in text and "| PPO |" not in text
    assert not (folder / "curves.png").exists() and not (folder / "sample_efficiency.png").exists()


def test_a_failed_or_killed_child_command_says_which_and_why(tmp_path):
    """rl.suite's runs go through cli.python_m: a failure quotes the log's last line, a killed
    child says it was killed (its log then ends with the command line, which says nothing)."""
    from cli import python_m

    log = tmp_path / "run.log"
    with pytest.raises(UsageError, match=r"json\.tool .*failed \(see .*run\.log\): exit 2: .*missing\.json"):
        python_m(["json.tool", str(tmp_path / "missing.json")], log)
    suicide = "import os, signal; os.kill(os.getpid(), signal.SIGKILL)"
    with pytest.raises(UsageError, match="killed by SIGKILL; rerun to resume it"):
        python_m(["timeit", "-n", "1", "-r", "1", suicide], log)
    assert log.read_text().count("$ -m") == 2  # both command lines logged


def test_probabilities_of_improvement_are_kept_by_content_and_reused(tmp_path, monkeypatch):
    import report.results

    monkeypatch.setattr(report.results, "P_IMPROVEMENT_REPS", 200)
    monkeypatch.setattr(report.results, "P_IMPROVEMENT_CACHE", tmp_path / "report" / "cache.json")
    better, worse = np.array([[1.0, 0.8], [0.9, 1.0]]), np.array([[0.1, 0.0], [0.2, 0.1]])
    first = report.results.p_improvement(better, worse)
    assert first[0] == 1.0 and len(json.loads((tmp_path / "report" / "cache.json").read_text())) == 1

    def no_bootstrap(*args, **kwargs):
        raise AssertionError("recomputed a pair the cache holds")

    monkeypatch.setattr(report.results, "probability_of_improvement_fast", no_bootstrap)
    assert report.results.p_improvement(better, worse) == first  # the same numbers, from the cache
    with pytest.raises(AssertionError, match="recomputed"):  # other scores: another key
        report.results.p_improvement(worse, better)


def test_a_methods_interval_does_not_depend_on_the_other_methods(tmp_path, monkeypatch):
    import report.results

    monkeypatch.setattr(report.results, "BOOTSTRAP_REPS", 300)
    rng = np.random.default_rng(0)  # scores of many values, so that the intervals' ends depend on the draws

    def runs(method):
        return [fake_record(method, k, {"a": list(rng.random(4)), "b": list(rng.random(4))}) for k in range(6)]

    ppo, other = runs("rgbd"), runs("cpca")
    alone = report.results.summarise({"rgbd": ppo})["rgbd"]
    beside = report.results.summarise({"cpca": other, "rgbd": ppo})["rgbd"]
    assert alone["success_mean"] == beside["success_mean"] and alone["spl_iqm"] == beside["spl_iqm"]


def test_a_torn_input_stops_the_suite_instead_of_poisoning_its_runs(tmp_path):
    engine = tmp_path / "nie.pt"
    torch_module = pytest.importorskip("torch")
    torch_module.save({"w": torch_module.arange(100_000.0)}, engine)
    engine.write_bytes(engine.read_bytes()[: engine.stat().st_size // 2])  # a killed export's leftover
    suite = {"name": "tiny", "prepare": {str(engine): [["train_nie", "data=x"]]}}
    with pytest.raises(ValueError, match=r"nie.pt: truncated or corrupt .*; delete it, and rl.suite makes it again"):
        prepare(suite, dry_run=False)


def test_a_ladder_is_reported_at_each_rung_and_drawn(tmp_path, monkeypatch):
    """Records with rungs: each rung gets its own table and verdicts, from that rung's episodes; the
    sample-efficiency plot has every method, the random policy and the scripted reference."""
    import report.results
    from report.tables import suite_report

    monkeypatch.setattr(report.results, "BOOTSTRAP_REPS", 300)
    folder = tmp_path / "res" / "ladder"
    # PPO learns by the last rung; the joint NIE fails early and succeeds late, everywhere
    at = {
        "rgbd": {30000: {"a": [0, 0], "b": [0, 0]}, 90000: {"a": [1, 0], "b": [1, 1]}},
        "nie-scratch": {30000: {"a": [0, 0], "b": [0, 0]}, 90000: {"a": [1, 1], "b": [1, 1]}},
    }
    for method, rungs in at.items():
        for seed in range(3):
            record = fake_record(method, seed, rungs[90000]) | {"task": "obsnav"}
            record["rungs"] = [
                {"rung": r, "global_step": r + 120, "test": {}, "episodes": fake_episodes(s)} for r, s in rungs.items()
            ]
            (folder / method).mkdir(parents=True, exist_ok=True)
            (folder / method / f"seed{seed}.json").write_text(json.dumps(record))
    (folder / "random").mkdir()
    for seed in range(3):
        record = fake_record("random", seed, {"a": [0, 0], "b": [0, 1]}) | {"task": "obsnav"}
        (folder / "random" / f"seed{seed}.json").write_text(json.dumps(record))
    (folder / "scripted.json").write_text(json.dumps({"overall": {"success": 0.9, "spl": 0.8}}))
    text = suite_report(folder)
    summary = json.loads((folder / "summary.json").read_text())
    assert list(summary["rungs"]) == ["30000", "90000"] and summary["rungs"]["30000"]["steps"] == [30120]
    assert summary["rungs"]["30000"]["methods"]["rgbd"]["success_mean"][0] == 0
    assert summary["rungs"]["90000"]["methods"]["rgbd"]["success_mean"][0] == pytest.approx(0.75)
    assert summary["rungs"]["90000"]["methods"]["nie-scratch"]["success_mean"][0] == 1
    assert summary["rungs"]["90000"]["methods"]["random"]["success_mean"][0] == pytest.approx(0.25)  # untrained
    assert "#### At 30k env steps (policies kept at 30120 steps)" in text and "#### At 90k env steps" in text
    assert (folder / "sample_efficiency.png").stat().st_size > 20_000


def test_a_scripted_reference_at_100_percent_shows_and_says_what_it_is(tmp_path, monkeypatch):
    """ObjPlace's oracle (the right push, then End) succeeds every time: its line must lie inside the
    axes, not on their top edge, and its legend must say what it does, not ObsNav's "knows the map"."""
    import data.atomic
    from report.ladder import plot_sample_efficiency

    figures = []
    monkeypatch.setattr(data.atomic, "save_figure_atomic", lambda fig, out: figures.append(fig))
    point = {"success_iqm": [0.5, 0.4, 0.6], "spl_iqm": [0.5, 0.4, 0.6], "runs": 3}
    rungs = {
        "30000": {"steps": [30000], "methods": {"rgbd": point}},
        "90000": {"steps": [90000], "methods": {"rgbd": point}},
    }
    references = {
        "scripted": {"success": 1.0, "spl": 1.0},
        "scripted_policy": "scripted (privileged): the right push, then End",
    }
    plot_sample_efficiency(rungs, tmp_path / "s.png", "t", {"rgbd": "PPO"}, references)
    for ax in figures[0].axes[:2]:
        oracle = [
            line for line in ax.lines if line.get_label() == "privileged scripted agent (the right push, then End)"
        ]
        assert len(oracle) == 1 and list(oracle[0].get_ydata()) == [100, 100]
        assert ax.get_ylim()[1] > 100


def test_a_planner_is_a_method_that_trains_nothing_and_is_recorded_beside_the_others(tmp_path, episodes_file):
    """planners: run rl.eval run=planner on the suite's test episodes (their own overrides last), no
    rl.train; the record says which model it searched, has no curve, and names its row by it."""
    from report.tables import row_label

    cfg = suite_config(tmp_path, episodes_file, only="planner-ego")
    cfg["suite"]["planners"] = {"planner-ego": ["planner.model=ego", "planner.samples=8", "count=1"]}
    cfg["suite"]["method_seeds"] = {"planner-ego": [0]}
    assert plan(cfg["suite"], None)[-1:] == [("planner-ego", 0)]
    commands = cell_commands(as_suite_config(cfg), "planner-ego", 0)
    assert len(commands) == 1 and commands[0][:3] == ["rl.eval", "run=planner", "task=objplace"]
    assert commands[0].index("count=1") > commands[0].index("count=2")  # the planner's own count wins
    [path] = run_suite(cfg)
    record = json.loads(path.read_text())
    assert record["config"]["policy"] == "planner" and record["config"]["planner"]["model"] == "ego"
    assert record["config"]["planner"]["samples"] == 8 and record["curve"] == [] and "rungs" not in record
    assert len(record["episodes"]) == 1 and not (path.parent.parent / "metrics.csv").exists()
    assert row_label(record) == "Planner (ego-motion only)"
    with pytest.raises(ValueError, match="both in methods: and planners:"):
        plan(cfg["suite"] | {"planners": {"rgbd": []}}, None)


def test_a_curriculum_nie_is_also_compared_with_ppo_of_the_same_curriculum(tmp_path, monkeypatch):
    import report.results
    from report.tables import suite_report

    monkeypatch.setattr(report.results, "BOOTSTRAP_REPS", 300)
    folder = tmp_path / "res" / "made_up"
    # PPO from scratch fails, PPO from the D2 policy gets half, the NIE from the D2 policy everything
    runs = {"rgbd": [0, 0, 0], "rgbd-from-d2": [0.5, 0.5, 0.5], "nie-pretrained-from-d2": [1, 1, 1]}
    for method, seeds in runs.items():
        (folder / method).mkdir(parents=True)
        for seed, v in enumerate(seeds):
            record = fake_record(method, seed, {"a": [v, v], "b": [v, v]})
            (folder / method / f"seed{seed}.json").write_text(json.dumps(record))
    text = suite_report(folder)
    written = json.loads((folder / "summary.json").read_text())
    pairs = {(c["method"], c["versus"]) for c in written["comparisons"]}
    assert pairs == {("nie-pretrained-from-d2", "rgbd"), ("nie-pretrained-from-d2", "rgbd-from-d2")}
    assert "compared with PPO started alike" in text
