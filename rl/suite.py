"""``python -m rl.suite suite=<name> [jobs=N] [only=method[/seed]]``: a seeded grid of runs, to records.

A suite (``conf/suite/<name>.yaml``) declares methods x seeds on one task, the
rl.train settings of every run and how each is evaluated. For each run the
suite trains (``python -m rl.train``), evaluates on the test episodes
(``python -m rl.eval``) and writes one small record,
``results/<suite>/<method>/seed<k>.json``: the resolved config, the code
version, the training curve and every test episode's outcome. Records are
what the tables come from (``python -m report dir=results/<suite>``). A suite
that shares another's episodes and budget can record into that one's folder
(``records_in:``), so that one table holds both (ablations_small joins
obsnav_small); the record still names the suite that ran it. One that would join with
another task, test, rungs or budget is refused.

It resumes: a run with a record is skipped, and a killed run resumes from
its checkpoint (rl.train's own resume). Missing inputs (episode files, a
pretrained engine) are made first by the commands the suite lists under
``prepare``. A record keeps the sha256 of the episode files it was made on:
records made on other episodes than the files hold now (they were made again)
stop the suite instead of being counted as done, and so does an existing
episode file whose ``.json`` says it was made with other settings than its
``prepare:`` command gives. ``jobs=N`` trains N runs side by side; beyond one
machine, give each job one part of the grid with ``only=`` and a Hydra launcher:
``python -m rl.suite -m suite=obsnav_small only=rgbd/0,rgbd/1,rgbd/2 hydra/launcher=joblib``.
"""

from __future__ import annotations

import hashlib
import json
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import rl.config  # noqa: F401  (registers the schema conf/rl_suite.yaml composes)
from cli import UsageError, code_version, config_group, hydra_command, python_m
from cli.platform_info import platform_info
from data.atomic import write_json_atomic
from rl.config import RANDOM
from rl.run_log import DIAGNOSTICS, read_metrics

CURVE_COLUMNS = ("update", "global_step", "success", "spl", "fdt", "reward", "entropy", "nie_loss")
CURVE_COLUMNS += tuple(DIAGNOSTICS)  # blank (None) in records of runs logged before them
MAX_CURVE_ROWS = 200  # the record keeps at most this many rows of metrics.csv, evenly spaced
_PRINT = threading.Lock()  # the jobs' threads and the main one print whole lines, never into each other's


def plan(suite: dict, only: str | None) -> list[tuple[str, int]]:
    """(method, seed) of every run of the suite, or of the part ``only`` names."""
    unknown = [m for m in suite.get("method_seeds", {}) if m not in suite["methods"]]
    if unknown:
        raise UsageError(
            f"suite {suite['name']}: method_seeds names {unknown}, not methods; valid: {list(suite['methods'])}"
        )
    if RANDOM in suite["methods"]:
        raise UsageError(f"suite {suite['name']}: {RANDOM!r} is no method to train; say random_baseline: true")
    seeds = {m: suite.get("method_seeds", {}).get(m, suite["seeds"]) for m in suite["methods"]}
    runs = [(m, int(s)) for m in suite["methods"] for s in seeds[m]]
    runs += [(RANDOM, int(s)) for s in suite["seeds"]] if suite.get("random_baseline") else []
    if only is None:
        return runs
    method, _, seed = str(only).partition("/")
    picked = [(m, s) for m, s in runs if m == method and (not seed or str(s) == seed)]
    if not picked:
        valid = ", ".join(f"{m}/{s}" for m, s in runs)
        raise UsageError(f"only={only!r} is no run of suite {suite['name']}; valid: a method or one of {valid}")
    return picked


def results_folder(cfg: dict) -> Path:
    """Where the suite's records go: results/<suite>/, or the folder of the suite it joins (records_in)."""
    return Path(cfg["results"]) / (cfg["suite"].get("records_in") or cfg["suite"]["name"])


JOINED_TRAIN_KEYS = ("episodes", "ppo", "total_steps")  # what a run's budget is; methods may differ in the rest


def check_joined(suite: dict) -> None:
    """A suite whose records join another's table (``records_in``) must be tested as that one is:
    the same task, test episodes, rungs and budget; else its rows would read as comparable and not be."""
    joined = suite.get("records_in")
    if not joined:
        return
    suites = config_group("suite")
    if joined not in suites:
        raise UsageError(f"suite {suite['name']}: records_in={joined!r} is no suite; valid: {', '.join(suites)}")
    other = suites[joined]

    def budget(s: dict) -> list[str]:
        return [a for a in s.get("train", []) if str(a).split("=")[0] in JOINED_TRAIN_KEYS]

    # the other is its file as written, this one composed: a setting left out is its default (empty)
    differ = [k for k in ("task", "eval", "eval_at") if (suite.get(k) or None) != (other.get(k) or None)]
    differ += ["train's " + "/".join(JOINED_TRAIN_KEYS)] if budget(suite) != budget(other) else []
    if differ:
        raise UsageError(
            f"suite {suite['name']} joins {joined}'s table (records_in) with another {', '.join(differ)}; "
            f"give it {joined}'s, or record into its own folder (drop records_in)"
        )


def record_path(cfg: dict, method: str, seed: int) -> Path:
    return results_folder(cfg) / method / f"seed{seed}.json"


def run_folder(cfg: dict, method: str, seed: int) -> Path:
    return Path(cfg["runs"]) / cfg["suite"]["name"] / method / f"seed{seed}"


def needed_inputs(suite: dict, runs: list[tuple[str, int]]) -> list[str]:
    """The ``prepare:`` paths that the settings of these runs name (``episodes=``, ``nie.checkpoint=``,
    the segmenter of a learned_seg method): ``only=rgbd`` builds no engine it does not use."""
    values = {str(a).partition("=")[2] for a in [*suite["train"], *suite["eval"]]}
    for method, _ in runs:
        values |= {str(a).partition("=")[2] for a in suite["methods"].get(method, [])}
        values |= {suite["segmenter"]} if method in suite["learned_seg"] else set()
    return [path for path in suite["prepare"] if path in values]


def prepare(suite: dict, dry_run: bool, runs: list[tuple[str, int]] | None = None) -> None:
    """Make each missing input the suite's ``runs`` (default: all) need, with the commands it lists for
    it. An episode file that exists must have been made with the settings its command gives (its
    ``.json`` says)."""
    needed = list(suite["prepare"]) if runs is None else needed_inputs(suite, runs)
    for path, commands in suite["prepare"].items():
        if path not in needed:
            continue
        if Path(path).exists():
            for args in commands:
                if args and args[0] == "rl.episodes" and (differ := _episode_settings_differ(path, args[1:])):
                    raise UsageError(
                        f"suite {suite['name']}: {path} was made with other settings than its prepare: command "
                        f"gives ({'; '.join(differ)}): delete it (and its .json) to make it again with these"
                    )
            if not dry_run:  # (a dry run only says what would run)
                check_input(path)
            continue
        for args in commands:
            print(f"{suite['name']}: making {path}: python -m {' '.join(map(str, args))}", flush=True)
            if not dry_run:
                python_m(args)
        if not dry_run and not Path(path).exists():
            raise UsageError(f"the commands suite {suite['name']} lists for {path} did not make it")


def check_input(path: str) -> None:
    """An input that exists must load: a torn engine (a killed export) would otherwise poison every run
    that uses it. Torch files are read whole (every member's CRC), episode files parsed."""
    if path.endswith((".pt", ".ckpt")):
        from data.torch_file import load_torch_file

        load_torch_file(path, "delete it, and rl.suite makes it again with the commands its prepare: lists")
    elif path.endswith(".jsonl"):
        from rl.episode_file import load_episodes

        load_episodes(path)


def episode_files(suite: dict) -> list[str]:
    """The episode files the suite's runs train and test on (their ``episodes=`` settings)."""
    files = [a.partition("=")[2] for a in [*suite["train"], *suite["eval"]] if str(a).startswith("episodes=")]
    return list(dict.fromkeys(files))


def episodes_sha256(suite: dict) -> dict[str, str]:
    return {path: hashlib.sha256(Path(path).read_bytes()).hexdigest() for path in episode_files(suite)}


def stale_records(suite: dict, records: list[Path]) -> list[str]:
    """Records made on other episodes than the suite's files hold now (a changed ``prepare:`` setting,
    regenerated files): they would be counted as done, and tabled beside runs on the new episodes.
    Records from before fingerprints were kept can't be checked and pass."""
    now = episodes_sha256(suite)
    stale = []
    for path in records:
        made_on = json.loads(path.read_text()).get("episodes_sha256")
        changed = [f for f, sha in (made_on or {}).items() if now.get(f, sha) != sha]
        stale += [f"{path} ({', '.join(changed)} changed since)"] if changed else []
    return stale


def _episode_settings_differ(path: str, overrides: list) -> list[str]:
    """The ``rl.episodes`` settings that the episode file's ``.json`` records with another value than
    the command's ``overrides`` give: every generation.* setting (one the command leaves out has its
    default), and task, split, scenes and count where the command gives them."""
    from dataclasses import asdict

    from hydra.core.override_parser.overrides_parser import OverridesParser

    from rl.tasks import GenerationConfig

    meta = Path(path).with_suffix(".json")
    if not meta.exists():  # not an rl.episodes file as it writes them: loading it will say so
        return []
    made = json.loads(meta.read_text())
    wanted = {f"generation.{k}": v for k, v in asdict(GenerationConfig()).items()}
    for override in OverridesParser.create().parse_overrides(list(map(str, overrides))):
        wanted[override.key_or_group] = override.value()
    recorded = {f"generation.{k}": v for k, v in made.get("generation", {}).items()}
    recorded |= {k: made[k] for k in ("task", "split", "scenes", "count") if k in made}
    return [
        f"{key}: {recorded[key]!r} in the file, {wanted[key]!r} in the command"
        for key in recorded
        if key in wanted and recorded[key] != wanted[key]
    ]


def run_one(cfg: dict, method: str, seed: int) -> Path:
    """Train, evaluate and record one run (resuming a killed one); returns its record."""
    suite, folder, record = cfg["suite"], run_folder(cfg, method, seed), record_path(cfg, method, seed)
    rungs = suite.get("eval_at") or []
    if method == RANDOM:  # nothing to train: the same test episodes, the policy's draws seeded by `seed`
        train = None
        evaluations = [
            ["rl.eval", "run=random", f"task={suite['task']}", *suite["eval"], f"seed={seed}", f"out={folder}"]
        ]
    else:
        train = ["rl.train", f"task={suite['task']}", *suite["train"], *suite["methods"][method]]
        train += [f"seed={seed}", f"out={folder}"] + ([f"eval_at=[{','.join(map(str, rungs))}]"] if rungs else [])
        evaluations = [["rl.eval", f"run={folder}", *suite["eval"], f"seed={seed}"]]
    if method in suite["learned_seg"]:  # the same episodes and seed, the segmenter's masks for the simulator's
        evaluations.append([*evaluations[0], "segmentation=learned", f"segmenter={suite['segmenter']}"])
    # the rungs: the policies kept on the way, on the same episodes (the random policy has one, untrained)
    evaluations += [[*evaluations[0], f"rung={r}"] for r in rungs if train is not None]
    if cfg["dry_run"]:
        with _PRINT:
            print("\n".join(f"python -m {' '.join(args)}" for args in [train, *evaluations] if args is not None))
        return record
    started, phases = time.time(), {}
    for args in ([train] if train is not None else []) + evaluations:
        began = time.perf_counter()
        python_m(args, folder / "suite.log")
        phases[phase_name(args)] = round(time.perf_counter() - began, 1)
    write_json_atomic(record, make_record(cfg, method, seed, folder, time.time() - started) | {"phases_s": phases})
    return record


def phase_name(args: list[str]) -> str:
    """The record's name for one command of a run: train, eval, eval_learned_seg or eval_step<rung>."""
    if args[0] == "rl.train":
        return "train"
    rung = next((a.split("=", 1)[1] for a in args if a.startswith("rung=")), None)
    learned = any(a == "segmentation=learned" for a in args)
    return "eval" + ("_learned_seg" if learned else "") + (f"_step{rung}" if rung else "")


def make_record(cfg: dict, method: str, seed: int, folder: Path, seconds: float) -> dict:
    """The committed trace of one run: what ran, on which code, how it learnt, every test outcome.
    ``seconds`` and ``phases_s`` time this invocation of the suite; ``train_s`` is rl.train's own clock,
    summed over the invocations that trained the policy (a killed run's redone work counted once), and
    ``invocations`` how many there were; ``train_platforms`` the platforms they ran on (one, unless the
    run was resumed on another machine: then ``platform``, the suite's, is only the last one's)."""
    import torch

    evaluation = json.loads((folder / "eval_test.json").read_text())
    if method == RANDOM:
        policy = {"config": {"policy": RANDOM, "task": {"name": cfg["suite"]["task"]}, "seed": seed}}
    else:
        policy = torch.load(folder / "policy.pt", map_location="cpu", weights_only=False)
    learned = {}
    if method in cfg["suite"]["learned_seg"]:
        with_learned = json.loads((folder / "eval_test_learned_seg.json").read_text())
        learned = {
            "test_learned_seg": {k: with_learned[k] for k in ("overall", "per_scene", "segmenter")},
            "episodes_learned_seg": with_learned["episodes"],
        }
    return {
        "suite": cfg["suite"]["name"],
        "method": method,
        "seed": seed,
        "task": cfg["suite"]["task"],
        "code_version": code_version(),
        "platform": platform_info() | run_threads(policy["config"]),
        "seconds": round(seconds, 1),
        **({} if method == RANDOM else training_wall(policy)),
        "episodes_sha256": episodes_sha256(cfg["suite"]),
        "config": policy["config"],
        "curve": [] if method == RANDOM else read_curve(folder / "metrics.csv"),
        "test": {k: evaluation[k] for k in ("overall", "per_scene", "episodes_file", "split")},
        "episodes": evaluation["episodes"],
        **learned,
        **rung_results(cfg, method, folder),
        **row_fields(cfg, method, policy),
    }


def row_fields(cfg: dict, method: str, policy: dict) -> dict:
    """What the report names the record's row by (report.tables.row_label): the suite's ``labels:`` entry
    for the method, and the engine the policy really used (a loaded one keeps its own predictor)."""
    fields = {"label": cfg["suite"].get("labels", {}).get(method)} if cfg["suite"].get("labels", {}).get(method) else {}
    nie = (policy.get("policy_config") or {}).get("nie") and (policy["policy_config"].get("nie_config") or {})
    return fields | ({"engine": nie.get("predictor")} if nie else {})


def training_wall(policy: dict) -> dict:
    """What rl.train's policy.pt says of the training's time and platforms (None where it predates them)."""
    wall = policy.get("wall", {})
    return {
        "train_s": wall.get("train_s"),
        "invocations": wall.get("invocations"),
        "train_platforms": wall.get("platforms"),
    }


def run_threads(config: dict) -> dict:
    """The torch threads the run itself used, where its config set them (this process may use others)."""
    return {"torch_threads": config["torch_threads"]} if config.get("torch_threads") else {}


def rung_results(cfg: dict, method: str, folder: Path) -> dict:
    """``{"rungs": [...]}``: each eval_at rung's test (the step its policy was kept at, the training's
    seconds to it, overall, every episode) and the final policy's, in order of steps; {} for a suite without rungs."""
    import torch

    rungs = cfg["suite"].get("eval_at") or []
    if not rungs or method == RANDOM:
        return {}
    out = []
    for rung in rungs:
        evaluation = json.loads((folder / f"eval_test_step{rung}.json").read_text())
        kept = torch.load(folder / "rungs" / f"step{rung}.pt", map_location="cpu", weights_only=False)
        out.append(_rung(rung, kept["training"]["global_step"], evaluation, kept))
    final = torch.load(folder / "policy.pt", map_location="cpu", weights_only=False)
    last = read_curve(folder / "metrics.csv")[-1]["global_step"]
    evaluation = json.loads((folder / "eval_test.json").read_text())
    if not any(r["global_step"] == int(last) for r in out):
        out.append(_rung(final["config"]["total_steps"], int(last), evaluation, final))
    return {"rungs": out}


def _rung(rung: int, step: int, evaluation: dict, policy: dict) -> dict:
    """One rung's part of the record; ``train_s``: the training's wall seconds to that policy (rl.train's clock)."""
    return {
        "rung": rung,
        "global_step": step,
        "train_s": policy.get("wall", {}).get("train_s"),
        "test": evaluation["overall"],
        "episodes": evaluation["episodes"],
    }


def read_curve(path: Path) -> list[dict]:
    """The record's curve: at most MAX_CURVE_ROWS rows of metrics.csv, evenly spaced, the last kept;
    None where a cell is blank or not finite (records are strict JSON)."""
    rows = read_metrics(path, CURVE_COLUMNS)
    step = max(1, -(-len(rows) // MAX_CURVE_ROWS))
    return rows[::step] + ([rows[-1]] if rows and (len(rows) - 1) % step else [])


def run_suite(cfg: dict) -> list[Path]:
    """Every run of the plan that has no record yet; returns the records of the plan."""
    suite = cfg["suite"]
    runs = plan(suite, cfg["only"])
    check_joined(suite)
    if isinstance(cfg["jobs"], bool) or not isinstance(cfg["jobs"], int) or cfg["jobs"] < 1:
        raise UsageError(f"jobs={cfg['jobs']!r}; must be an integer >= 1")
    unknown = [m for m in suite["learned_seg"] if m not in suite["methods"]]
    if unknown:
        raise UsageError(
            f"suite {suite['name']}: learned_seg names {unknown}, not methods; valid: {list(suite['methods'])}"
        )
    todo = [(m, s) for m, s in runs if not record_path(cfg, m, s).exists()]
    print(f"suite {suite['name']}: {len(runs)} runs, {len(runs) - len(todo)} recorded, {len(todo)} to run", flush=True)
    prepare(suite, cfg["dry_run"], todo)
    done = [record_path(cfg, m, s) for m, s in runs if (m, s) not in todo]
    if not cfg["dry_run"] and (stale := stale_records(suite, done)):
        raise UsageError(
            f"suite {suite['name']}: {len(stale)} records were made on other episodes than the suite's files "
            "hold now: " + "; ".join(stale) + ". Delete (or move) them to rerun those runs on these episodes, "
            "or restore the episode files they were made on"
        )
    if suite["learned_seg"] and not cfg["dry_run"] and not Path(suite["segmenter"]).exists():
        raise FileNotFoundError(
            f"segmenter={suite['segmenter']}: no such file; list it under the suite's prepare: or train one "
            "with `python -m train_seg data=DIR export=PATH`"
        )
    with ThreadPoolExecutor(cfg["jobs"]) as pool:
        futures = {pool.submit(run_one, cfg, m, s): (m, s) for m, s in todo}
        for future in futures:
            method, seed = futures[future]
            done = "would record" if cfg["dry_run"] else "recorded"
            recorded = future.result()
            with _PRINT:
                print(f"{suite['name']}: {method} seed {seed}: {done} {recorded}", flush=True)
    return [record_path(cfg, m, s) for m, s in runs]


def _suite_job(cfg: dict) -> None:
    records = run_suite(cfg)
    if not cfg["dry_run"]:
        print(f"tables: python -m report dir={results_folder(cfg)} ({len(records)} records of this suite there)")


main = hydra_command("rl_suite", _suite_job)

if __name__ == "__main__":
    main()
