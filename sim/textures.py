"""Subtle surface textures for the room's floor, walls and ceiling.

pybullet's renderers shade a flat face in one colour, so a camera close to a
wall saw a single flat colour (about 4 % of a random policy's frames): the
visual encoder got nothing from them. A faint pattern (plaster noise on walls
and ceiling, boards on the floor) gives every view some texture. The textures
are pure functions of their names, written once per process as PNG files
(pybullet loads textures from files) and multiplied by each surface's colour.
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
from pathlib import Path

import cv2
import numpy as np

from sim.seeding import stable_rng

SIZE = 128  # texels per side; the texture stretches over each face
TEXTURE_VERSION = 1


def _smooth_noise(name: str, cells: int, low: int, high: int) -> np.ndarray:
    """Value noise: random values on a coarse grid, smoothly interpolated, in [low, high]."""
    coarse = stable_rng("texture", TEXTURE_VERSION, name).random((cells, cells)).astype(np.float32)
    fine = cv2.resize(coarse, (SIZE, SIZE), interpolation=cv2.INTER_CUBIC)
    fine = (fine - fine.min()) / max(float(np.ptp(fine)), 1e-6)
    return low + fine * (high - low)


def _grain(name: str) -> np.ndarray:
    """Independent noise per texel: what a camera a hand's width from a wall still sees."""
    return stable_rng("texture", TEXTURE_VERSION, name).random((SIZE, SIZE))


def plaster() -> np.ndarray:
    return (
        0.6 * _smooth_noise("plaster-coarse", 6, 0, 1)
        + 0.25 * _smooth_noise("plaster-fine", 32, 0, 1)
        + 0.15 * _grain("plaster-grain")
    )


def boards() -> np.ndarray:
    """Floor boards: bands of slightly different tone with a fine grain along them."""
    rng = stable_rng("texture", TEXTURE_VERSION, "boards")
    bands = np.repeat(rng.random(8), SIZE // 8)[:, None]
    return 0.6 * bands + 0.4 * _smooth_noise("boards-fine", 48, 0, 1)


PATTERNS = {"plaster": plaster, "boards": boards}
LOW, HIGH = 222, 255  # texel range: the surface colour is darkened by at most 13 %


@functools.cache
def texture_file(name: str) -> str:
    """Path of the named texture's PNG, shared by every process (written once, atomically)."""
    texels = np.round(LOW + (HIGH - LOW) * np.clip(PATTERNS[name](), 0, 1)).astype(np.uint8)
    png = cv2.imencode(".png", np.repeat(texels[..., None], 3, axis=2))[1].tobytes()
    path = Path(tempfile.gettempdir()) / f"pushnav-{name}-{hashlib.sha256(png).hexdigest()[:16]}.png"
    if not path.exists():
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_bytes(png)
        os.replace(tmp, path)  # another process writing the same bytes at once is harmless
    return str(path)
