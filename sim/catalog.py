"""The object catalog: 20 pushable categories x 5 procedural variants.

Every object is a :class:`~sim.shapes.BodyDesign` composed of primitives in the
design frame (footprint centred at the origin, bottom at z = 0, +x is the
object's front). Each category has a builder that draws its silhouette from a
few sampled dimensions, plus its own mass, friction and colour ranges, so a push
moves a sofa differently from an apple. Variants 1-4 are for train/val and
variant 5 for test; variant 5 takes the last palette colour, which no train
variant uses, and some categories also give it its own style.

All random choices come from ``stable_rng("object", CATALOG_VERSION, category,
variant)``: the same (category, variant) is the same object on every machine.
Bump :data:`CATALOG_VERSION` whenever a design changes.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from cli import UsageError
from sim.seeding import stable_rng
from sim.shapes import BOX, CYLINDER, SPHERE, BodyDesign, Part

CATALOG_VERSION = 1

from sim.vocab import CATEGORIES, NUM_CATEGORIES, TEST_VARIANTS, TRAIN_VARIANTS, VARIANTS  # noqa: E402, F401


def split_variants(split: str) -> tuple[int, ...]:
    """The object variants a scene split uses: the held-out variant in test scenes only."""
    return TEST_VARIANTS if split == "test" else TRAIN_VARIANTS


_HALF_PI = math.pi / 2
_ALONG_X = (0.0, _HALF_PI, 0.0)  # cylinder axis along x (faces, loaves)
_ALONG_Y = (_HALF_PI, 0.0, 0.0)  # cylinder axis along y

RGBA = tuple[float, float, float, float]


def category_index(name: str) -> int:
    """0-based index of a category in :data:`CATEGORIES`."""
    try:
        return CATEGORIES.index(name)
    except ValueError:
        raise UsageError(f"unknown category {name!r}; valid categories: {', '.join(CATEGORIES)}") from None


@dataclass(frozen=True)
class ObjectSpec:
    """One catalog object: its identity and the body design to build."""

    category: str
    variant: int
    design: BodyDesign

    @property
    def mass(self) -> float:
        return self.design.mass

    @property
    def friction(self) -> float:
        return self.design.friction

    @property
    def rolling_friction(self) -> float:
        return self.design.rolling_friction

    @property
    def size(self) -> np.ndarray:
        """Full extents (x, y, z) of the design's bounding box, metres."""
        lo, hi = self.design.aabb()
        return hi - lo

    @property
    def height(self) -> float:
        return float(self.size[2])

    @property
    def is_test(self) -> bool:
        return self.variant in TEST_VARIANTS


# --- part helpers: plain floats in, Part out --------------------------------------------------


def _f3(v) -> tuple[float, float, float]:
    return tuple(float(x) for x in v)  # type: ignore[return-value]


def _box(size, pos, rgba, rpy=(0.0, 0.0, 0.0), collide=True) -> Part:
    return Part(BOX, _f3(size), _f3(pos), rgba, _f3(rpy), collide)


def _cyl(radius, height, pos, rgba, rpy=(0.0, 0.0, 0.0), collide=True) -> Part:
    return Part(CYLINDER, (float(radius), float(height)), _f3(pos), rgba, _f3(rpy), collide)


def _sphere(radius, pos, rgba, collide=True) -> Part:
    return Part(SPHERE, (float(radius),), _f3(pos), rgba, (0.0, 0.0, 0.0), collide)


def _detail_box(size, pos, rgba, rpy=(0.0, 0.0, 0.0)) -> Part:
    return _box(size, pos, rgba, rpy, collide=False)


def _shade(rgba: RGBA, factor: float) -> RGBA:
    """Darker (<1) or lighter (>1) version of a colour."""
    return tuple(float(np.clip(c * factor, 0.0, 1.0)) for c in rgba[:3]) + (rgba[3],)  # type: ignore[return-value]


def _rgba(rgb) -> RGBA:
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0)


BLACK = _rgba((0.05, 0.05, 0.06))
DARK = _rgba((0.15, 0.15, 0.17))
WHITE = _rgba((0.93, 0.93, 0.9))
METAL = _rgba((0.7, 0.7, 0.72))
WOOD = _rgba((0.45, 0.3, 0.18))
GREEN_STEM = _rgba((0.25, 0.45, 0.12))
BROWN_STEM = _rgba((0.3, 0.2, 0.1))


def _four_legs(span_x, span_y, height, thick, rgba) -> list[Part]:
    """Four square legs, bottoms on the floor, centres at (+-span_x/2, +-span_y/2).

    Boxes, not cylinders: pybullet meshes every curved part for rendering, which
    makes building a body several times slower.
    """
    return [
        _box((thick, thick, height), (sx * span_x / 2, sy * span_y / 2, height / 2), rgba)
        for sx in (-1, 1)
        for sy in (-1, 1)
    ]


def _splayed_legs(n, top_radius, height, thick, splay, rgba) -> list[Part]:
    """n square legs on a circle, feet leaning out by ``splay`` (rad) for a wider stance.

    Each leg spans z in [0, height] exactly; its top starts at ``top_radius``.
    """
    zc = height / 2
    length = 2 * (zc - thick / 2 * math.sin(splay)) / math.cos(splay)  # lowest corner lands on z = 0
    rc = top_radius + zc * math.tan(splay)
    legs = []
    for i in range(n):
        a = 2 * math.pi * (i + 0.5) / n
        # pitch -splay tilts the top inwards; yaw turns that tilt towards the leg's direction
        legs.append(_box((thick, thick, length), (rc * math.cos(a), rc * math.sin(a), zc), rgba, (0.0, -splay, a)))
    return legs


# --- category builders: (rng, variant, main colour) -> parts -----------------------------------
# Dimensions: x = depth (front is +x), y = width, z = height.


def _alarm_clock(rng, variant, c):
    d, w, h = rng.uniform(0.05, 0.07), rng.uniform(0.10, 0.14), rng.uniform(0.08, 0.11)
    face_r, face_z = 0.36 * min(w, h), 0.52 * h
    parts = [
        _box((d, w, h), (0, 0, h / 2), c),
        _cyl(face_r, 0.004, (d / 2 + 0.001, 0, face_z), WHITE, _ALONG_X, collide=False),
    ]
    if variant == 5:  # twin-bell clock
        parts += [_sphere(0.022, (0, s * w * 0.3, h + 0.01), METAL, collide=False) for s in (-1, 1)]
    else:
        parts.append(_detail_box((0.02, 0.03, 0.006), (0, 0, h + 0.002), _shade(c, 0.6)))  # snooze button
    # clock hands, just proud of the face
    hx = d / 2 + 0.0045
    parts.append(_detail_box((0.002, 0.004, face_r * 0.75), (hx, 0, face_z + face_r * 0.33), BLACK))
    parts.append(_detail_box((0.002, face_r * 0.55, 0.004), (hx, face_r * 0.25, face_z), BLACK))
    return parts


def _apple(rng, variant, c):
    r = rng.uniform(0.035, 0.045)
    return [
        _sphere(r, (0, 0, r), c),
        _detail_box((0.005, 0.005, 0.018), (0, 0, 2 * r + 0.004), BROWN_STEM),
        _detail_box((0.016, 0.008, 0.002), (0.008, 0, 2 * r + 0.004), GREEN_STEM, rpy=(0, -0.4, 0)),
    ]


def _tomato(rng, variant, c):
    # three overlapping spheres: wider than tall, and it rests on three points instead of rolling
    r = rng.uniform(0.026, 0.032)
    off = 0.38 * r
    parts = [_sphere(r, (off * math.cos(a), off * math.sin(a), r), c) for a in (0, 2.1, 4.2)]
    top = r + math.sqrt(r * r - off * off)
    for yaw in (0.0, math.pi / 3, 2 * math.pi / 3):  # star of sepals, boxes for build speed
        parts.append(_detail_box((0.9 * r, 0.012, 0.004), (0, 0, top + 0.001), GREEN_STEM, (0, 0, yaw)))
    parts.append(_detail_box((0.005, 0.005, 0.012), (0, 0, top + 0.006), GREEN_STEM))
    return parts


def _lettuce(rng, variant, c):
    r = rng.uniform(0.08, 0.1)
    parts = [_sphere(r, (0, 0, r), c)]
    # outer leaves: bulges around the head, drawn only
    for i in range(3):  # only three: each sphere adds build time (see _four_legs)
        a = 2 * math.pi * i / 3 + rng.uniform(-0.3, 0.3)
        lr = r * rng.uniform(0.5, 0.6)
        parts.append(_sphere(lr, (0.6 * r * math.cos(a), 0.6 * r * math.sin(a), lr + 0.003), _shade(c, 0.8), False))
    return parts


def _bread(rng, variant, c):
    if variant == 5:  # baguette proportions
        length, w = rng.uniform(0.45, 0.55), rng.uniform(0.07, 0.08)
    else:
        length, w = rng.uniform(0.22, 0.32), rng.uniform(0.10, 0.13)
    r = w / 2
    h = max(rng.uniform(0.04, 0.06), r)  # the crown's centre stays at or above its radius: no rolling
    crown = h + r
    parts = [
        _box((length, w, h), (0, 0, h / 2), _shade(c, 0.85)),
        _cyl(r, length - 0.01, (0, 0, h), c, _ALONG_X),
    ]
    for i in (-1, 0, 1):  # score marks across the crown
        parts.append(_detail_box((0.012, w * 0.35, 0.008), (i * length * 0.25, 0, crown - 0.003), _shade(c, 1.35)))
    return parts


def _upholstered(rng, c, width, depth, height, n_cushions) -> list[Part]:
    """Arm chair / sofa: legs, a base up to the seat, two arms and a back."""
    leg_h = rng.uniform(0.06, 0.1)
    seat_h = rng.uniform(0.40, 0.45)
    arm_h = rng.uniform(0.58, 0.66)
    arm_w = rng.uniform(0.12, 0.17)
    back_t = rng.uniform(0.15, 0.22)
    wood = _shade(WOOD, rng.uniform(0.6, 1.2))
    inner_w = width - 2 * arm_w
    parts = _four_legs(depth - 0.1, width - 0.1, leg_h + 0.005, 0.05, wood)
    parts += [
        _box((depth, inner_w, seat_h - leg_h), (0, 0, (seat_h + leg_h) / 2), c),
        _box((back_t, inner_w, height - leg_h), (-depth / 2 + back_t / 2, 0, (height + leg_h) / 2), c),
    ]
    for s in (-1, 1):
        parts.append(_box((depth, arm_w, arm_h - leg_h), (0, s * (width - arm_w) / 2, (arm_h + leg_h) / 2), c))
    # seat and back cushions, slightly lighter, drawn only
    seat_d = depth - back_t - 0.02
    cw = inner_w / n_cushions
    cushion = _shade(c, 1.15)
    for i in range(n_cushions):
        y = -inner_w / 2 + cw * (i + 0.5)
        parts.append(_detail_box((seat_d, cw - 0.015, 0.04), (depth / 2 - seat_d / 2, y, seat_h + 0.005), cushion))
        back_z = (seat_h + height) / 2 + 0.02
        parts.append(_detail_box((0.05, cw - 0.015, height - seat_h - 0.1), (-depth / 2 + back_t, y, back_z), cushion))
    return parts


def _armchair(rng, variant, c):
    return _upholstered(rng, c, rng.uniform(0.75, 0.9), rng.uniform(0.75, 0.9), rng.uniform(0.85, 0.98), 1)


def _sofa(rng, variant, c):
    width = rng.uniform(1.8, 2.2)
    n = 2 if variant == 5 else int(rng.integers(2, 4))
    return _upholstered(rng, c, width, rng.uniform(0.85, 0.95), rng.uniform(0.8, 0.9), n)


def _box_obj(rng, variant, c):
    sx, sy, sz = rng.uniform(0.3, 0.6), rng.uniform(0.3, 0.6), rng.uniform(0.25, 0.5)
    if variant == 5:  # plastic storage crate with a wider lid
        lid = 0.04
        return [
            _box((sx, sy, sz - lid), (0, 0, (sz - lid) / 2), c),
            _box((sx + 0.02, sy + 0.02, lid), (0, 0, sz - lid / 2), _shade(c, 0.7)),
            _detail_box((0.004, sy * 0.3, 0.03), (sx / 2 + 0.002, 0, sz * 0.7), _shade(c, 0.5)),  # handle
        ]
    tape = _rgba((0.8, 0.7, 0.5))
    return [
        _box((sx, sy, sz), (0, 0, sz / 2), c),
        _detail_box((sx + 0.004, 0.05, 0.004), (0, 0, sz + 0.001), tape),  # tape over the flap seam
        _detail_box((0.004, 0.05, sz * 0.25), (sx / 2 + 0.001, 0, sz * 0.875), tape),
        _detail_box((0.004, 0.05, sz * 0.25), (-sx / 2 - 0.001, 0, sz * 0.875), tape),
    ]


def _chair(rng, variant, c):
    w, d = rng.uniform(0.42, 0.48), rng.uniform(0.42, 0.48)
    seat_h, top = rng.uniform(0.43, 0.47), rng.uniform(0.85, 0.95)
    t, seat_t = rng.uniform(0.035, 0.045), 0.04
    fx, rx, ly = d / 2 - t / 2, -d / 2 + t / 2, w / 2 - t / 2
    seat = _shade(c, 1.1) if variant != 5 else _rgba((0.85, 0.85, 0.82))
    parts = [
        _box((t, t, seat_h - seat_t), (fx, -ly, (seat_h - seat_t) / 2), c),
        _box((t, t, seat_h - seat_t), (fx, ly, (seat_h - seat_t) / 2), c),
        _box((t, t, top), (rx, -ly, top / 2), c),  # rear legs run up as back posts
        _box((t, t, top), (rx, ly, top / 2), c),
        _box((d, w, seat_t), (0, 0, seat_h - seat_t / 2), seat),
    ]
    if variant == 5:  # ladder back: two rails
        for z in (top - 0.05, seat_h + 0.2):
            parts.append(_box((0.02, w - 2 * t, 0.05), (rx, 0, z), c))
    else:
        panel_h = rng.uniform(0.2, 0.3)
        parts.append(_box((0.02, w - 2 * t, panel_h), (rx, 0, top - 0.02 - panel_h / 2), c))
    return parts


def _desk(rng, variant, c):
    w, d, h = rng.uniform(1.1, 1.4), rng.uniform(0.55, 0.7), rng.uniform(0.73, 0.77)
    top_t, ped_w, side_t = 0.03, rng.uniform(0.38, 0.45), 0.03
    under = h - top_t
    side = -1 if variant != 5 else 1  # test desks have their drawers on the other side
    ped_y = side * (w / 2 - ped_w / 2)
    body = _shade(c, 0.9)
    parts = [
        _box((d, w, top_t), (0, 0, h - top_t / 2), c),
        _box((d - 0.04, ped_w, under), (-0.02, ped_y, under / 2), body),
        _box((d - 0.04, side_t, under), (-0.02, -side * (w / 2 - side_t / 2), under / 2), body),
        _box((0.02, w - ped_w - side_t, 0.35), (-d / 2 + 0.03, -side * (ped_w - side_t) / 2, under - 0.175), body),
    ]
    n_drawers = 3
    dh = under / n_drawers
    for i in range(n_drawers):  # drawer fronts and handles on the +x face
        z = dh * (i + 0.5)
        parts.append(_detail_box((0.006, ped_w - 0.03, dh - 0.02), (d / 2 - 0.02 + 0.003, ped_y, z), _shade(c, 1.1)))
        parts.append(_detail_box((0.012, 0.1, 0.015), (d / 2 - 0.02 + 0.01, ped_y, z + dh * 0.25), METAL))
    return parts


def _dining_table(rng, variant, c):
    w, d, h = rng.uniform(1.2, 1.6), rng.uniform(0.8, 0.9), rng.uniform(0.73, 0.77)
    top_t = 0.04
    leg_c = _shade(c, 0.85)
    parts = [_box((d, w, top_t), (0, 0, h - top_t / 2), c)]
    if variant == 5:  # trestle: two end posts on wide feet, joined by a stretcher
        for s in (-1, 1):
            y = s * (w / 2 - 0.2)
            parts.append(_box((0.08, 0.08, h - top_t), (0, y, (h - top_t) / 2), leg_c))
            parts.append(_box((d * 0.8, 0.1, 0.05), (0, y, 0.025), leg_c))
        parts.append(_box((0.05, w - 0.4, 0.08), (0, 0, 0.3), leg_c))
    else:
        t = rng.uniform(0.06, 0.08)
        parts += _four_legs(d - 0.12 - t, w - 0.12 - t, h - top_t, t, leg_c)
        apron_h = 0.08
        for s in (-1, 1):  # aprons along the long sides, drawn only
            parts.append(_detail_box((0.02, w - 0.2, apron_h), (s * (d / 2 - 0.08), 0, h - top_t - apron_h / 2), leg_c))
    return parts


def _dog_bed(rng, variant, c):
    w, d, h = rng.uniform(0.6, 0.8), rng.uniform(0.45, 0.6), rng.uniform(0.15, 0.25)
    base_t, rim = rng.uniform(0.06, 0.08), rng.uniform(0.08, 0.1)
    front_h = 0.6 * h  # lower front rim: the way in
    parts = [
        _box((d, w, base_t), (0, 0, base_t / 2), _shade(c, 0.9)),
        _box((rim, w, h), (-d / 2 + rim / 2, 0, h / 2), c),
        _box((rim, w, front_h), (d / 2 - rim / 2, 0, front_h / 2), c),
    ]
    for s in (-1, 1):
        parts.append(_box((d - 2 * rim, rim, h), (0, s * (w / 2 - rim / 2), h / 2), c))
    inner = _rgba((0.9, 0.86, 0.78)) if variant != 5 else _rgba((0.3, 0.3, 0.35))
    parts.append(_detail_box((d - 2 * rim, w - 2 * rim, 0.01), (0, 0, base_t + 0.004), inner))
    return parts


def _garbage_can(rng, variant, c):
    r, h = rng.uniform(0.15, 0.2), rng.uniform(0.35, 0.6)
    lid_t = 0.03
    lid = _shade(c, 0.7)
    if variant == 5:  # square bin
        return [
            _box((2 * r, 1.6 * r, h - lid_t), (0, 0, (h - lid_t) / 2), c),
            _box((2 * r + 0.02, 1.6 * r + 0.02, lid_t), (0, 0, h - lid_t / 2), lid),
            _detail_box((0.05, 0.1, 0.015), (r + 0.02, 0, 0.02), BLACK),  # pedal
        ]
    return [
        _cyl(r, h - lid_t, (0, 0, (h - lid_t) / 2), c),
        _cyl(r + 0.01, lid_t, (0, 0, h - lid_t / 2), lid),
        _detail_box((0.05, 0.1, 0.015), (r + 0.02, 0, 0.02), BLACK),
    ]


def _laptop(rng, variant, c):
    d, w = rng.uniform(0.22, 0.26), rng.uniform(0.32, 0.38)
    base_t, th = 0.02, 0.007
    tilt = math.radians(rng.uniform(12, 25))  # screen leans back from vertical
    sh = d * 0.95
    axis = np.array([-math.sin(tilt), 0.0, math.cos(tilt)])  # screen's local z after the tilt
    normal = np.array([math.cos(tilt), 0.0, math.sin(tilt)])  # its front face
    hinge = np.array([-d / 2 + th / 2, 0.0, base_t])
    centre = hinge + axis * sh / 2
    rpy = (0.0, -tilt, 0.0)
    return [
        _box((d, w, base_t), (0, 0, base_t / 2), c),
        _box((th, w, sh), centre, c, rpy),
        _detail_box((0.002, w - 0.03, sh - 0.03), centre + normal * (th / 2 + 0.001), BLACK, rpy),  # display
        _detail_box((d * 0.45, w - 0.05, 0.002), (-0.02, 0, base_t + 0.001), DARK),  # keyboard
        _detail_box((d * 0.25, w * 0.3, 0.002), (d * 0.33, 0, base_t + 0.001), _shade(c, 0.85)),  # touchpad
    ]


def _microwave(rng, variant, c):
    w, d, h = rng.uniform(0.45, 0.55), rng.uniform(0.33, 0.4), rng.uniform(0.27, 0.32)
    fx = d / 2 + 0.002
    door_w = 0.7 * w
    door_y = -w / 2 + 0.01 + door_w / 2
    panel_w = w - door_w - 0.03
    return [
        _box((d, w, h), (0, 0, h / 2), c),
        _detail_box((0.004, door_w, h - 0.03), (fx, door_y, h / 2), _shade(c, 0.8)),
        _detail_box((0.004, door_w * 0.75, h * 0.65), (fx + 0.002, door_y - 0.02, h / 2), BLACK),  # window
        _detail_box((0.004, panel_w, h - 0.04), (fx, w / 2 - 0.01 - panel_w / 2, h / 2), DARK),  # controls
        _detail_box((0.012, 0.015, h * 0.6), (fx + 0.006, door_y + door_w / 2 - 0.02, h / 2), METAL),  # handle
    ]


def _pillow(rng, variant, c):
    w, d, t = rng.uniform(0.45, 0.6), rng.uniform(0.3, 0.4), rng.uniform(0.1, 0.14)
    # a plump core and a thinner edge slab at mid-height read as a stuffed pillow
    return [
        _box((d * 0.88, w * 0.9, t), (0, 0, t / 2), c),
        _box((d, w, 0.45 * t), (0, 0, t / 2), _shade(c, 0.92)),
        _detail_box((d + 0.006, w + 0.006, 0.01), (0, 0, t / 2), _shade(c, 0.7)),  # piping
    ]


def _pot(rng, variant, c):
    r, h = rng.uniform(0.1, 0.14), rng.uniform(0.12, 0.18)
    parts = [_cyl(r, h, (0, 0, h / 2), c)]
    for s in (-1, 1):
        parts.append(_box((0.04, 0.05, 0.015), (0, s * (r + 0.02), h - 0.025), BLACK))
    if rng.random() < 0.5 or variant == 5:  # lid with a knob
        parts.append(_cyl(r - 0.005, 0.008, (0, 0, h + 0.004), _shade(c, 0.85), collide=False))
        parts.append(_detail_box((0.025, 0.025, 0.02), (0, 0, h + 0.016), BLACK))
    else:  # open: a dark inside
        parts.append(_cyl(r - 0.008, 0.004, (0, 0, h + 0.001), _shade(c, 0.35), collide=False))
    return parts


def _side_table(rng, variant, c):
    s, h = rng.uniform(0.4, 0.55), rng.uniform(0.5, 0.65)
    top_t = 0.03
    if variant == 5:  # round top on a pedestal
        r = s / 2 + 0.02
        return [
            _cyl(r, top_t, (0, 0, h - top_t / 2), c),
            _cyl(0.03, h - top_t - 0.03, (0, 0, (h - top_t + 0.03) / 2), _shade(c, 0.8)),
            _cyl(0.75 * r, 0.03, (0, 0, 0.015), _shade(c, 0.8)),
        ]
    top = _box((s, s, top_t), (0, 0, h - top_t / 2), c)
    if rng.random() < 0.5:  # cabinet with a drawer
        body = _shade(c, 0.85)
        return [
            top,
            _box((s - 0.04, s - 0.04, h - top_t), (0, 0, (h - top_t) / 2), body),
            _detail_box((0.006, s - 0.08, 0.12), (s / 2 - 0.017, 0, h - top_t - 0.09), _shade(c, 1.1)),
            _sphere(0.012, (s / 2 - 0.01, 0, h - top_t - 0.09), METAL, collide=False),
        ]
    t = 0.04
    return [
        top,
        *_four_legs(s - t - 0.02, s - t - 0.02, h - top_t, t, c),
        _box((s - 0.04, s - 0.04, 0.02), (0, 0, 0.15), _shade(c, 0.85)),  # lower shelf
    ]


def _stool(rng, variant, c):
    r, h = rng.uniform(0.16, 0.19), rng.uniform(0.5, 0.7)
    seat_t = rng.uniform(0.04, 0.05)
    n_legs = 3 if variant == 5 else int(rng.integers(3, 5))
    leg_c = _shade(c, 0.7) if variant != 5 else METAL
    splay = math.radians(rng.uniform(6, 10))
    leg_h, top_r = h - seat_t + 0.01, 0.62 * r  # legs reach 1 cm into the seat
    parts = [_cyl(r, seat_t, (0, 0, h - seat_t / 2), c)]
    parts += _splayed_legs(n_legs, top_r, leg_h, rng.uniform(0.03, 0.04), splay, leg_c)
    ring_z = 0.35 * h  # footrest disc reaching the legs at that height, drawn only
    parts.append(_cyl(top_r + (leg_h - ring_z) * math.tan(splay), 0.015, (0, 0, ring_z), leg_c, collide=False))
    return parts


def _television(rng, variant, c):
    w = rng.uniform(0.9, 1.2)
    sh = w * 9 / 16 + 0.03
    sd = rng.uniform(0.04, 0.06)
    foot_t, neck_h = 0.02, rng.uniform(0.06, 0.1)
    z0 = foot_t + neck_h  # screen bottom
    parts = [
        _box((sd, w, sh), (-0.02, 0, z0 + sh / 2), c),
        _detail_box((0.003, w - 0.03, sh - 0.03), (-0.02 + sd / 2 + 0.0015, 0, z0 + sh / 2), BLACK),
    ]
    stand = _shade(c, 0.8)
    if variant == 5:  # two feet near the ends
        for s in (-1, 1):
            y = s * w * 0.38
            parts.append(_box((0.04, 0.04, neck_h + 0.01), (-0.02, y, foot_t + neck_h / 2), stand))
            parts.append(_box((0.24, 0.05, foot_t), (0, y, foot_t / 2), stand))
    else:
        parts.append(_box((0.04, 0.1, neck_h + 0.01), (-0.02, 0, foot_t + neck_h / 2), stand))
        parts.append(_box((rng.uniform(0.22, 0.28), rng.uniform(0.35, 0.45), foot_t), (0, 0, foot_t / 2), stand))
    return parts


# --- the registry --------------------------------------------------------------------------


@dataclass(frozen=True)
class _Recipe:
    build: Callable[[np.random.Generator, int, RGBA], list[Part]]
    mass: tuple[float, float]  # kg
    friction: tuple[float, float]  # lateral, sampled uniformly
    rolling: float  # rolling and spinning friction
    palette: tuple[tuple[float, float, float], ...]  # one colour per variant; the last is test-only


_RECIPES: dict[str, _Recipe] = {
    "AlarmClock": _Recipe(_alarm_clock, (0.2, 0.5), (0.4, 0.6), 0.005,
        ((0.8, 0.1, 0.1), (0.1, 0.1, 0.12), (0.2, 0.4, 0.8), (0.9, 0.9, 0.88), (0.95, 0.75, 0.1))),
    "Apple": _Recipe(_apple, (0.1, 0.25), (0.5, 0.7), 0.03,
        ((0.78, 0.08, 0.08), (0.45, 0.75, 0.2), (0.9, 0.8, 0.25), (0.85, 0.35, 0.1), (0.42, 0.04, 0.14))),
    "ArmChair": _Recipe(_armchair, (15.0, 30.0), (0.6, 0.85), 0.01,
        ((0.45, 0.25, 0.12), (0.8, 0.72, 0.58), (0.2, 0.4, 0.25), (0.35, 0.4, 0.5), (0.85, 0.6, 0.1))),
    "Box": _Recipe(_box_obj, (1.0, 4.0), (0.5, 0.7), 0.005,
        ((0.72, 0.55, 0.35), (0.65, 0.5, 0.3), (0.78, 0.62, 0.42), (0.6, 0.45, 0.28), (0.2, 0.45, 0.75))),
    "Bread": _Recipe(_bread, (0.3, 0.6), (0.6, 0.8), 0.02,
        ((0.8, 0.55, 0.25), (0.6, 0.38, 0.18), (0.88, 0.7, 0.42), (0.7, 0.45, 0.22), (0.92, 0.68, 0.3))),
    "Chair": _Recipe(_chair, (4.0, 8.0), (0.35, 0.55), 0.005,
        ((0.65, 0.48, 0.3), (0.35, 0.2, 0.1), (0.12, 0.12, 0.12), (0.9, 0.9, 0.86), (0.7, 0.12, 0.12))),
    "Desk": _Recipe(_desk, (20.0, 35.0), (0.3, 0.5), 0.005,
        ((0.6, 0.42, 0.25), (0.35, 0.22, 0.12), (0.92, 0.92, 0.9), (0.15, 0.15, 0.15), (0.35, 0.5, 0.45))),
    "DiningTable": _Recipe(_dining_table, (25.0, 45.0), (0.3, 0.5), 0.005,
        ((0.6, 0.42, 0.25), (0.4, 0.25, 0.13), (0.75, 0.6, 0.42), (0.9, 0.9, 0.88), (0.25, 0.25, 0.3))),
    "DogBed": _Recipe(_dog_bed, (1.5, 4.0), (0.7, 0.9), 0.02,
        ((0.5, 0.35, 0.25), (0.3, 0.35, 0.45), (0.6, 0.6, 0.6), (0.25, 0.4, 0.3), (0.85, 0.4, 0.55))),
    "GarbageCan": _Recipe(_garbage_can, (1.0, 4.0), (0.4, 0.6), 0.01,
        ((0.6, 0.62, 0.65), (0.15, 0.15, 0.15), (0.2, 0.45, 0.25), (0.25, 0.35, 0.6), (0.95, 0.6, 0.15))),
    "Laptop": _Recipe(_laptop, (1.5, 2.5), (0.3, 0.5), 0.005,
        ((0.75, 0.76, 0.78), (0.3, 0.3, 0.33), (0.08, 0.08, 0.08), (0.9, 0.9, 0.9), (0.8, 0.55, 0.5))),
    "Lettuce": _Recipe(_lettuce, (0.3, 0.6), (0.6, 0.8), 0.04,
        ((0.45, 0.75, 0.25), (0.35, 0.65, 0.2), (0.55, 0.8, 0.35), (0.3, 0.55, 0.18), (0.5, 0.15, 0.32))),
    "Microwave": _Recipe(_microwave, (10.0, 16.0), (0.4, 0.6), 0.005,
        ((0.92, 0.92, 0.9), (0.1, 0.1, 0.1), (0.7, 0.7, 0.72), (0.5, 0.5, 0.52), (0.75, 0.12, 0.1))),
    "Pillow": _Recipe(_pillow, (0.3, 0.8), (0.7, 0.9), 0.02,
        ((0.95, 0.95, 0.92), (0.9, 0.85, 0.7), (0.35, 0.5, 0.75), (0.55, 0.55, 0.58), (0.95, 0.5, 0.2))),
    "Pot": _Recipe(_pot, (1.0, 2.5), (0.3, 0.5), 0.005,
        ((0.65, 0.66, 0.68), (0.12, 0.12, 0.13), (0.75, 0.15, 0.1), (0.72, 0.45, 0.25), (0.1, 0.55, 0.55))),
    "SideTable": _Recipe(_side_table, (5.0, 12.0), (0.3, 0.5), 0.005,
        ((0.6, 0.42, 0.25), (0.35, 0.22, 0.12), (0.9, 0.9, 0.88), (0.2, 0.2, 0.2), (0.3, 0.45, 0.65))),
    "Sofa": _Recipe(_sofa, (35.0, 60.0), (0.6, 0.85), 0.01,
        ((0.5, 0.5, 0.52), (0.15, 0.2, 0.4), (0.8, 0.72, 0.58), (0.4, 0.25, 0.15), (0.1, 0.5, 0.5))),
    "Stool": _Recipe(_stool, (2.0, 5.0), (0.3, 0.5), 0.005,
        ((0.65, 0.48, 0.3), (0.35, 0.2, 0.1), (0.15, 0.15, 0.15), (0.9, 0.9, 0.86), (0.2, 0.6, 0.3))),
    "Television": _Recipe(_television, (8.0, 15.0), (0.4, 0.6), 0.005,
        ((0.08, 0.08, 0.08), (0.2, 0.2, 0.22), (0.6, 0.6, 0.62), (0.12, 0.14, 0.2), (0.92, 0.92, 0.9))),
    "Tomato": _Recipe(_tomato, (0.08, 0.2), (0.5, 0.7), 0.03,
        ((0.85, 0.1, 0.08), (0.9, 0.3, 0.1), (0.65, 0.05, 0.05), (0.9, 0.2, 0.25), (0.95, 0.75, 0.1))),
}  # fmt: skip
assert tuple(_RECIPES) == CATEGORIES


def _jitter(rng, rgb) -> RGBA:
    """The palette colour with a small random offset, so variants of one colour differ a bit."""
    return _rgba(np.clip(np.asarray(rgb) + rng.uniform(-0.03, 0.03, 3), 0.0, 1.0))


@functools.cache  # an unbounded lru_cache
def _build_spec(category: str, variant: int) -> ObjectSpec:
    recipe = _RECIPES[category]
    rng = stable_rng("object", CATALOG_VERSION, category, variant)
    colour = _jitter(rng, recipe.palette[variant - 1])
    parts = tuple(recipe.build(rng, variant, colour))
    design = BodyDesign(
        parts=parts,
        mass=float(rng.uniform(*recipe.mass)),
        friction=float(rng.uniform(*recipe.friction)),
        rolling_friction=recipe.rolling,
        tags={"category": category, "variant": variant, "catalog_version": CATALOG_VERSION},
    )
    return ObjectSpec(category, variant, design)


def object_spec(category: str, variant: int) -> ObjectSpec:
    """The catalog object for (category, variant); deterministic and cached."""
    category_index(category)  # raises with the valid names
    if variant not in VARIANTS:
        raise UsageError(f"unknown variant {variant!r} for {category}; valid variants: {VARIANTS}")
    return _build_spec(category, int(variant))


def all_specs(variants: tuple[int, ...] = VARIANTS) -> Iterator[ObjectSpec]:
    """Every (category, variant) spec, categories in catalog order."""
    for category in CATEGORIES:
        for variant in variants:
            yield object_spec(category, variant)
