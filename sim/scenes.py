"""The 120 procedural scenes: names, groups, splits and layouts.

Every scene is a pure function of its name: ``scene_spec("kitchen_07")`` gives
the same room on every machine. Per room type, scenes 1-20 are train, 21-25
val and 26-30 test, following the AI2-THOR practice the paper uses.

A room spans x in [0, width], y in [0, depth] (metres, floor at z = 0). Some
kitchens and living rooms are L-shaped: a rectangular ``notch`` in one corner
is solid wall. Furniture stands against the walls (its back to the wall) or,
for kitchen islands, free in the room; its plan-view footprint is a rectangle.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from cli import UsageError
from sim.furniture import default_size, furniture_design
from sim.seeding import stable_rng
from sim.shapes import BodyDesign

SCENE_VERSION = 1
ROOM_TYPES = ("kitchen", "living_room", "bedroom", "bathroom")
GROUPS = {"kitchens": "kitchen", "living_rooms": "living_room", "bedrooms": "bedroom", "bathrooms": "bathroom"}
SCENES_PER_TYPE = 30
SPLITS = {"train": range(1, 21), "val": range(21, 26), "test": range(26, 31)}
CELL = 0.25
WALL_HEIGHT = 2.5

# Room sizes (width range, depth range) in metres, and the chance of an L shape.
ROOM_SIZES = {
    "kitchen": ((4.0, 6.0), (3.5, 5.0), 0.3),
    "living_room": ((5.0, 7.5), (4.0, 6.0), 0.35),
    "bedroom": ((4.0, 5.5), (3.5, 5.0), 0.0),
    "bathroom": ((3.0, 4.0), (3.0, 4.0), 0.0),
}
# Furniture per room type: (kind, how many (min, max), placement). The first
# entries are what makes the room recognisable and are always placed.
FURNISHING = {
    "kitchen": [
        ("counter", (1, 2), "wall"),
        ("fridge", (1, 1), "wall"),
        ("stove", (1, 1), "wall"),
        ("island", (0, 1), "free"),
    ],
    "living_room": [("tv_stand", (1, 1), "wall"), ("shelf", (1, 2), "wall"), ("cabinet", (0, 1), "wall")],
    "bedroom": [
        ("bed", (1, 1), "wall"),
        ("wardrobe", (1, 1), "wall"),
        ("nightstand", (1, 2), "wall"),
        ("dresser", (0, 1), "wall"),
    ],
    "bathroom": [
        ("bathtub", (1, 1), "wall"),
        ("vanity", (1, 1), "wall"),
        ("toilet", (1, 1), "wall"),
        ("cabinet", (0, 1), "wall"),
    ],
}
# Floor and wall colours per room type (RGB), jittered per scene.
COLOURS = {
    "kitchen": {
        "floor": [(0.82, 0.82, 0.80), (0.62, 0.60, 0.58), (0.75, 0.70, 0.62)],
        "wall": [(0.93, 0.90, 0.80), (0.80, 0.88, 0.84)],
    },
    "living_room": {
        "floor": [(0.55, 0.38, 0.24), (0.66, 0.50, 0.34), (0.45, 0.32, 0.22)],
        "wall": [(0.90, 0.86, 0.78), (0.78, 0.80, 0.86)],
    },
    "bedroom": {
        "floor": [(0.72, 0.66, 0.56), (0.52, 0.56, 0.66), (0.60, 0.46, 0.36)],
        "wall": [(0.86, 0.82, 0.90), (0.92, 0.90, 0.84)],
    },
    "bathroom": {
        "floor": [(0.92, 0.92, 0.94), (0.60, 0.72, 0.80), (0.78, 0.78, 0.74)],
        "wall": [(0.84, 0.92, 0.95), (0.95, 0.95, 0.95)],
    },
}
WALLS = ("south", "east", "north", "west")  # y = 0, x = width, y = depth, x = 0
_WALL_YAW = {"south": np.pi, "east": -np.pi / 2, "north": 0.0, "west": np.pi / 2}
CLEARANCE = 0.2  # agent radius used when checking that the free floor stays connected


@dataclass(frozen=True)
class FurnitureItem:
    kind: str
    x: float  # footprint centre
    y: float
    yaw: float  # multiple of 90 degrees; the design's back (+y) faces the wall
    footprint: tuple[float, float, float, float]  # (x0, y0, x1, y1) in the world
    design: BodyDesign


@dataclass(frozen=True)
class SceneSpec:
    name: str
    room_type: str
    split: str
    width: float
    depth: float
    notch: tuple[float, float, float, float] | None
    floor_rgba: tuple[float, float, float, float]
    wall_rgba: tuple[float, float, float, float]
    furniture: tuple[FurnitureItem, ...]

    def inside(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether (x, y) is on the room's floor, allowing ``margin`` beyond the walls."""
        if not (-margin <= x <= self.width + margin and -margin <= y <= self.depth + margin):
            return False
        if self.notch is None:
            return True
        x0, y0, x1, y1 = self.notch
        return not (x0 + margin < x < x1 - margin and y0 + margin < y < y1 - margin)


# ---------------------------------------------------------------- names ----


def all_scene_names() -> list[str]:
    return [f"{t}_{i:02d}" for t in ROOM_TYPES for i in range(1, SCENES_PER_TYPE + 1)]


def scene_names(room_type: str | None = None, split: str | None = None) -> list[str]:
    """Scene names, optionally only of one room type and/or split."""
    if room_type is not None and room_type not in ROOM_TYPES:
        raise UsageError(f"unknown room type {room_type!r}; valid room types: {', '.join(ROOM_TYPES)}")
    if split is not None and split not in SPLITS:
        raise UsageError(f"unknown split {split!r}; valid splits: {', '.join(SPLITS)}")
    types = ROOM_TYPES if room_type is None else (room_type,)
    indices = range(1, SCENES_PER_TYPE + 1) if split is None else SPLITS[split]
    return [f"{t}_{i:02d}" for t in types for i in indices]


def parse_scene_name(name: str) -> tuple[str, int]:
    """'kitchen_07' -> ('kitchen', 7); anything else is an error listing the choices."""
    room_type, _, number = name.rpartition("_")
    if room_type in ROOM_TYPES and number.isdigit() and 1 <= int(number) <= SCENES_PER_TYPE and len(number) == 2:
        return room_type, int(number)
    raise UsageError(
        f"unknown scene {name!r}; scenes are <room type>_<01..{SCENES_PER_TYPE}> with room types "
        f"{', '.join(ROOM_TYPES)} (e.g. kitchen_01, bathroom_30), or one of the groups "
        f"{', '.join([*GROUPS, 'all'])}"
    )


def split_of(name: str) -> str:
    _, index = parse_scene_name(name)
    return next(split for split, indices in SPLITS.items() if index in indices)


def resolve_scenes(selection: str | list[str], split: str | None = None) -> list[str]:
    """Expand a comma-separated selection of scene names and groups.

    ``"kitchens"``, ``"living_rooms,bedrooms"``, ``"kitchen_03"``, ``"all"``;
    with ``split`` only that split's scenes are kept. Order is preserved and
    duplicates dropped.
    """
    if split is not None and split not in SPLITS:
        raise UsageError(f"split={split!r}; valid: {', '.join(SPLITS)}, or null for every split")
    items = selection.split(",") if isinstance(selection, str) else list(selection)
    names: list[str] = []
    for item in (str(s).strip() for s in items):
        if not item:
            continue
        if item == "all":
            names += scene_names(split=split)
        elif item in GROUPS:
            names += scene_names(GROUPS[item], split)
        else:
            parse_scene_name(item)
            if split is None or split_of(item) == split:
                names.append(item)
    if not names and split is not None:
        lo, hi = SPLITS[split][0], SPLITS[split][-1]
        raise UsageError(
            f"scenes={selection!r} has no {split} scene ({split} scenes are <room type>_{lo:02d} to _{hi:02d}); "
            f"e.g. scenes=kitchens split={split}, or split=null"
        )
    if not names:
        raise UsageError(
            f"scenes={selection!r} names no scene; give scene names or groups: {', '.join([*GROUPS, 'all'])}, "
            "or e.g. kitchen_01"
        )
    return list(dict.fromkeys(names))


# --------------------------------------------------------------- layout ----


@functools.lru_cache(maxsize=256)
def scene_spec(name: str) -> SceneSpec:
    """The deterministic layout of a named scene."""
    room_type, _ = parse_scene_name(name)
    rng = stable_rng("scene", SCENE_VERSION, name)
    (w_lo, w_hi), (d_lo, d_hi), p_notch = ROOM_SIZES[room_type]
    width = _on_grid(rng.uniform(w_lo, w_hi))
    depth = _on_grid(rng.uniform(d_lo, d_hi))
    notch = None
    if rng.random() < p_notch:
        nw, nd = _on_grid(rng.uniform(1.0, width * 0.35)), _on_grid(rng.uniform(1.0, depth * 0.35))
        corner = rng.integers(4)
        x0 = 0.0 if corner in (0, 3) else width - nw
        y0 = 0.0 if corner in (0, 1) else depth - nd
        notch = (x0, y0, x0 + nw, y0 + nd)
    colours = COLOURS[room_type]
    floor = _jitter(colours["floor"][rng.integers(len(colours["floor"]))], rng)
    wall = _jitter(colours["wall"][rng.integers(len(colours["wall"]))], rng)
    palette = {"wood": _jitter((0.55, 0.40, 0.26), rng, 0.12), "accent": _jitter(tuple(rng.uniform(0.2, 0.9, 3)), rng)}

    placed: list[FurnitureItem] = []
    for kind, (lo, hi), placement in FURNISHING[room_type]:
        for copy in range(int(rng.integers(lo, hi + 1))):
            required = copy < lo
            item = _place(kind, placement, width, depth, notch, placed, rng, palette, tries=60 if required else 20)
            if item is None and required:
                raise RuntimeError(f"scene {name}: could not place required {kind}; bump SCENE_VERSION rules")
            if item is not None:
                placed.append(item)
    return SceneSpec(name, room_type, split_of(name), width, depth, notch, floor, wall, tuple(placed))


def _on_grid(v: float) -> float:
    return round(v / CELL) * CELL


def _jitter(rgb, rng, amount=0.05) -> tuple[float, float, float, float]:
    c = np.clip(np.asarray(rgb) + rng.uniform(-amount, amount, 3), 0.0, 1.0)
    return (*map(float, c), 1.0)


def _place(kind, placement, width, depth, notch, placed, rng, palette, tries) -> FurnitureItem | None:
    for _ in range(tries):
        w, d = default_size(kind, rng)
        if placement == "free":
            yaw = float(rng.choice([0.0, np.pi / 2]))
            ex, ey = (w, d) if yaw == 0.0 else (d, w)
            margin = 1.0  # islands keep a walkway all round
            if width - 2 * margin < ex or depth - 2 * margin < ey:
                return None
            cx, cy = (
                rng.uniform(margin + ex / 2, width - margin - ex / 2),
                rng.uniform(margin + ey / 2, depth - margin - ey / 2),
            )
        else:
            wall = WALLS[rng.integers(4)]
            yaw = _WALL_YAW[wall]
            along = width if wall in ("south", "north") else depth
            if w > along - 0.2:
                continue
            t = rng.uniform(w / 2 + 0.05, along - w / 2 - 0.05)
            ex, ey = (w, d) if wall in ("south", "north") else (d, w)
            cx, cy = {
                "south": (t, d / 2),
                "north": (t, depth - d / 2),
                "west": (d / 2, t),
                "east": (width - d / 2, t),
            }[wall]
        footprint = (cx - ex / 2, cy - ey / 2, cx + ex / 2, cy + ey / 2)
        obstacles = [it.footprint for it in placed] + ([notch] if notch else [])
        if any(_overlap(footprint, other, gap=0.05) for other in obstacles):
            continue
        if not _floor_connected(width, depth, obstacles + [footprint]):
            continue
        return FurnitureItem(
            kind, float(cx), float(cy), float(yaw), footprint, furniture_design(kind, w, d, rng, palette)
        )
    return None


def _overlap(a, b, gap: float) -> bool:
    return a[0] < b[2] + gap and b[0] < a[2] + gap and a[1] < b[3] + gap and b[1] < a[3] + gap


def plan_free_cells(width: float, depth: float, rects, clearance: float = CLEARANCE) -> np.ndarray:
    """Cells (nx, ny) whose centre is at least ``clearance`` from every wall and rectangle.

    A plan-view estimate used while laying out furniture; the simulator's own
    navigation grid is computed from the real collision geometry.
    """
    nx, ny = int(round(width / CELL)), int(round(depth / CELL))
    xs = (np.arange(nx) + 0.5) * CELL
    ys = (np.arange(ny) + 0.5) * CELL
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    free = (gx >= clearance) & (gx <= width - clearance) & (gy >= clearance) & (gy <= depth - clearance)
    for x0, y0, x1, y1 in rects:
        dx = np.maximum(np.maximum(x0 - gx, gx - x1), 0.0)
        dy = np.maximum(np.maximum(y0 - gy, gy - y1), 0.0)
        free &= np.hypot(dx, dy) >= clearance
    return free


def _floor_connected(width, depth, rects) -> bool:
    """True when the free floor is one connected region covering a good share of the room."""
    free = plan_free_cells(width, depth, rects)
    total = free.sum()
    if total < 0.35 * free.size:
        return False
    seed = np.argwhere(free)[0]
    reached = np.zeros_like(free)
    reached[tuple(seed)] = True
    while True:
        grown = reached.copy()
        grown[1:] |= reached[:-1]
        grown[:-1] |= reached[1:]
        grown[:, 1:] |= reached[:, :-1]
        grown[:, :-1] |= reached[:, 1:]
        grown &= free
        if (grown == reached).all():
            return bool(reached.sum() == total)
        reached = grown
