"""Deterministic random generators derived from names.

Python's ``hash`` is salted per process, so scene and object layouts derive
their generators from a SHA-256 of their names instead: the same name gives
the same world on every machine and in every worker process.
"""

from __future__ import annotations

import hashlib

import numpy as np


def stable_rng(*keys: object) -> np.random.Generator:
    """A generator seeded from the given keys (joined with '/')."""
    text = "/".join(str(k) for k in keys)
    seed = int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")
    return np.random.default_rng(seed)
