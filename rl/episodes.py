"""``python -m rl.episodes task=obsnav split=train count=200``: episode datasets.

Writes ``episodes/<task>/<split>.jsonl`` (one EpisodeSpec per line) and
``episodes/<task>/<split>.json`` (version, config, counts), both atomically.
Episodes cycle over the split's scenes; episode k of scene s draws from a
seed derived from (seed, task, scene, k). Seeds that give no valid episode
(ObsNav: not blockable, or not solvable by pushes within the search depth)
are skipped and counted.
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

import collect.config  # noqa: F401  (resolvers)
from data.atomic import write_json_atomic, write_text_atomic
from rl.tasks import EPISODES_VERSION, GENERATORS, TASKS, EpisodeSpec, GenerationConfig
from sim.config import CONF_DIR, WorldConfig
from sim.scenes import resolve_scenes
from sim.seeding import stable_rng
from sim.world import World

PAPER_COUNTS = {"train": 10000, "val": 2500, "test": 2500}
OmegaConf.register_new_resolver("paper_count", lambda split: PAPER_COUNTS.get(split, 100), replace=True)


def generate(
    task: str,
    split: str,
    scenes: str,
    count: int,
    seed: int,
    gen: GenerationConfig,
    resolution: int = 64,
    progress: bool = True,
) -> tuple[list[EpisodeSpec], int]:
    """``count`` episodes of a task and split, and how many seeds were skipped."""
    if task not in TASKS:
        raise ValueError(f"task={task!r}; valid tasks: {', '.join(TASKS)}")
    names = resolve_scenes(scenes, split)
    cfg = WorldConfig()
    cfg.camera.resolution = resolution
    world = World(cfg)
    episodes, skipped, k = [], 0, 0
    bar = tqdm(total=count, desc=f"{task} {split}", unit="ep", disable=not progress)
    while len(episodes) < count:
        scene = names[k % len(names)]
        index = k // len(names)
        ep_seed = int(stable_rng("rl-episode", seed, task, scene, index).integers(2**63 - 1))
        spec = GENERATORS[task](world, scene, ep_seed, len(episodes), gen)
        k += 1
        if spec is None:
            skipped += 1
            if skipped > 20 * count + 100:
                raise RuntimeError(f"{task}/{split}: {skipped} seeds gave no episode; relax the generation settings")
            continue
        episodes.append(spec)
        bar.update(1)
    bar.close()
    world.close()
    return episodes, skipped


def write(out: Path, split: str, episodes: list[EpisodeSpec], meta: dict) -> Path:
    path = out / f"{split}.jsonl"
    write_text_atomic(path, "".join(json.dumps(e.to_json()) + "\n" for e in episodes))
    write_json_atomic(out / f"{split}.json", {"version": EPISODES_VERSION, "count": len(episodes), **meta})
    return path


def load_episodes(path: str | Path, task: str | None = None) -> list[EpisodeSpec]:
    """Episodes from a ``<split>.jsonl``, checking the version in its ``.json``."""
    path = Path(path)
    meta_path = path.with_suffix(".json")
    if not path.exists() or not meta_path.exists():
        raise FileNotFoundError(
            f"{path}: no episode dataset; make one with `python -m rl.episodes task={task or 'obsnav'} "
            f"split={path.stem} count=N`"
        )
    meta = json.loads(meta_path.read_text())
    if meta.get("version") != EPISODES_VERSION:
        raise ValueError(
            f"{path}: episode version {meta.get('version')}, this code reads {EPISODES_VERSION}; regenerate"
        )
    episodes = [EpisodeSpec.from_json(json.loads(line)) for line in path.read_text().splitlines() if line]
    if task and any(e.task != task for e in episodes):
        raise ValueError(f"{path} holds episodes of another task than {task}")
    return episodes


@hydra.main(config_path=str(CONF_DIR), config_name="episodes", version_base="1.3")
def main(cfg: DictConfig) -> None:
    c = OmegaConf.to_container(cfg, resolve=True)
    try:
        gen = GenerationConfig(**c["generation"])
        episodes, skipped = generate(
            c["task"], c["split"], c["scenes"], c["count"], c["seed"], gen, c["resolution"], c["progress"]
        )
    except (ValueError, RuntimeError) as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    meta = {
        "task": c["task"],
        "split": c["split"],
        "scenes": c["scenes"],
        "seed": c["seed"],
        "skipped_seeds": skipped,
        "generation": asdict(gen),
    }
    path = write(Path(c["out"]), c["split"], episodes, meta)
    print(f"wrote {len(episodes)} {c['task']} {c['split']} episodes to {path} ({skipped} seeds gave none)")


if __name__ == "__main__":
    main()
