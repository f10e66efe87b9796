"""Errors that name the file at fault and say what to do."""

from __future__ import annotations

from pathlib import Path


class ShardError(ValueError):
    """A shard file is missing, truncated, corrupt or of an unknown schema."""

    def __init__(self, path: str | Path, problem: str, fix: str = "delete it and rerun the collector to rewrite it"):
        self.path = Path(path)
        super().__init__(f"{self.path}: {problem}; {fix}")
