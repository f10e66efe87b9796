"""Errors that name the file at fault and say what to do."""

from __future__ import annotations

from pathlib import Path

from cli import UsageError

REDO_MANIFEST = (
    "rerun the collect command that made the dataset (its README.md shows it): once every shard is "
    "finished it rewrites manifest.json, stats.json and README.md from the shards/*.json records"
)


class ShardError(UsageError):
    """A shard file is missing, truncated, corrupt or of an unknown schema."""

    def __init__(self, path: str | Path, problem: str, fix: str = "delete it and rerun the collector to rewrite it"):
        self.path = Path(path)
        super().__init__(f"{self.path}: {problem}; {fix}")


class DatasetError(ShardError):
    """A dataset path is not a directory, or its manifest is truncated or corrupt.

    A ShardError, so that every entry point that reports shard errors in one
    line reports these too.
    """

    def __init__(self, path: str | Path, problem: str, fix: str = REDO_MANIFEST):
        super().__init__(path, problem, fix)
