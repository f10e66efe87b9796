"""``python -m collect.rerender src=SRC out=DST [resolution=N] [world.camera.renderer=egl] ...``

The command; the record source that renders a stored shard again is ``collect.replay``.
Re-rendering from stored state: each transition of a collected dataset is
rendered again, without running physics, from what its row stores (the scene,
each object's category, variant and pose, the agent's pose). The new dataset
has the same rows (actions, poses, outcomes), new images, intrinsics and
visibility flags, and its own manifest, statistics and card; it is collected
like any other (shards, resume, locks), so an interrupted run continues.

The world is deterministic and poses are stored at full precision, so at the
source's own settings the images come out byte for byte as stored
(tests/test_rerender.py checks this). Only settings that change how the stored
states are seen may differ from the source's: ``resolution``, ``world.camera.*``,
``format``; and the runtime ones, ``out``, ``workers``, ``progress``, ``shards``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from omegaconf import OmegaConf

from cli import UsageError
from cli.args import key_value_only
from collect.config import CollectConfig, validate
from collect.run import collect
from data.readers import load_manifest

CHANGEABLE = ("resolution", "format", "out", "workers", "progress", "shards")
CHANGEABLE_PREFIXES = ("world.camera.",)
STATE_FIELDS = ("rgb", "depth", "segmentation", "intrinsics", "visible_before", "visible_after")  # what is redone


def rerender_config(source: str | Path, overrides: list[str]) -> CollectConfig:
    """The source dataset's collect config with ``overrides`` (only those that keep its states)."""
    source = Path(source)
    manifest = load_manifest(source)  # one line saying what is wrong with an unfinished or foreign folder
    config = manifest["config"]
    for item in overrides:
        key = item.partition("=")[0].lstrip("+")
        if "=" not in item or not (key in CHANGEABLE or key.startswith(CHANGEABLE_PREFIXES)):
            raise UsageError(
                f"{item!r}: re-rendering may set {', '.join(CHANGEABLE)} and world.camera.*; the rest "
                "(scenes, seeds, episodes, physics) is the source's, stored in its rows"
            )
    merged = OmegaConf.merge(OmegaConf.create(config), OmegaConf.from_dotlist(overrides))
    if not any(o.startswith("world.camera.resolution=") for o in overrides):
        merged.world.camera.resolution = merged.resolution  # as conf/collect.yaml interpolates it
    if not any(o.startswith("out=") for o in overrides):
        merged.out = str(source.parent / f"{source.name}_rerendered_{merged.resolution}")
    if Path(merged.out).resolve() == source.resolve():
        raise UsageError(f"out={merged.out} is the source itself; name another folder")
    merged.rerender_from = str(source)
    return validate(merged)


USAGE = "python -m collect.rerender src=DATASET [out=DST] [resolution=N] [world.camera.renderer=egl]"


def main(argv: list[str] | None = None) -> int:
    args = key_value_only(sys.argv[1:] if argv is None else list(argv), "collect.rerender", positional="src")
    sources = [a.partition("=")[2] for a in args if a.startswith("src=")]
    if len(sources) != 1:
        raise UsageError(f"name the dataset to re-render once, as src=DIR: {USAGE}")
    out = collect(rerender_config(sources[0], [a for a in args if not a.startswith("src=")]))
    print(f"re-rendered {sources[0]} into {out}")
    return 0


if __name__ == "__main__":
    from cli import run_main

    run_main(main)
