"""Static furniture that scenes place against walls.

Each kind is a :class:`~sim.shapes.BodyDesign` with mass 0 (fixed, never
pushed). Design frame: the footprint is centred on the origin and spans
x in [-width/2, width/2] (along the wall) and y in [-depth/2, depth/2]; the
back (wall side) is y = +depth/2 and the front faces -y; the floor is z = 0.

Every part lies inside the footprint in plan, and the colliding parts reach
the floor under everything else, so what the agent bumps into is (almost)
the footprint box and nothing can slide under a piece. Colliding carcasses
stop ``_INSET`` short of the front so that handles and seams (visual-only
parts, ``collide=False``) still fit inside the footprint.
"""

from __future__ import annotations

import math

import numpy as np

from cli import UsageError
from sim.shapes import BOX, CYLINDER, BodyDesign, Part

_INSET = 0.015  # carcass front sits this far behind y = -depth/2; handles live in the gap
_MIN_SCALE = 0.6  # smallest accepted footprint side, as a share of the kind's smallest default
_MAX_PARTS = 16  # pybullet's createVisualShapeArray crashes (segfault) on more

# Default colour choices, drawn with the caller's rng when no palette is given.
_WOODS = [
    (0.76, 0.60, 0.42, 1.0),  # oak
    (0.45, 0.30, 0.20, 1.0),  # walnut
    (0.62, 0.42, 0.28, 1.0),  # cherry
    (0.92, 0.91, 0.88, 1.0),  # white lacquer
    (0.55, 0.57, 0.60, 1.0),  # grey
    (0.36, 0.45, 0.40, 1.0),  # sage paint
    (0.22, 0.28, 0.40, 1.0),  # navy paint
]
_TOPS = [
    (0.20, 0.20, 0.22, 1.0),  # dark granite
    (0.85, 0.84, 0.80, 1.0),  # light quartz
    (0.55, 0.40, 0.26, 1.0),  # butcher block
    (0.45, 0.47, 0.50, 1.0),  # concrete
]
_ACCENTS = [
    (0.70, 0.20, 0.20, 1.0),
    (0.20, 0.40, 0.70, 1.0),
    (0.25, 0.55, 0.35, 1.0),
    (0.85, 0.65, 0.20, 1.0),
    (0.55, 0.35, 0.60, 1.0),
    (0.80, 0.55, 0.50, 1.0),
]
_METALS = [(0.75, 0.76, 0.78, 1.0), (0.15, 0.15, 0.16, 1.0), (0.80, 0.68, 0.40, 1.0)]
_CERAMIC = (0.95, 0.95, 0.94, 1.0)
_DARK = (0.08, 0.08, 0.09, 1.0)
_GLASS = (0.78, 0.88, 0.90, 0.35)  # the tiny renderer ignores alpha; OpenGL shows it see-through


def _shade(rgba, f):
    """Darker (f < 1) or lighter (f > 1) version of a colour, alpha kept."""
    return tuple(float(min(1.0, c * f)) for c in rgba[:3]) + (rgba[3],)


def _pick(rng, options):
    return tuple(options[int(rng.integers(len(options)))])


def _palette(rng, palette):
    # Always draw the defaults so the rng stream does not depend on `palette`.
    col = {
        "wood": _pick(rng, _WOODS),
        "top": _pick(rng, _TOPS),
        "accent": _pick(rng, _ACCENTS),
        "metal": _pick(rng, _METALS),
        "ceramic": _CERAMIC,
    }
    col.update({k: tuple(v) for k, v in (palette or {}).items()})
    return col


# ---------------------------------------------------------------- primitives


def _block(lo, hi, rgba, collide=True):
    """Box from its lower and upper corners."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return Part(BOX, tuple(hi - lo), tuple((lo + hi) / 2), tuple(rgba), collide=collide)


def _cyl(x, y, z0, z1, radius, rgba, collide=False):
    """Upright cylinder standing on z0."""
    return Part(CYLINDER, (radius, z1 - z0), (x, y, (z0 + z1) / 2), tuple(rgba), collide=collide)


def _knob(x, z, face, rgba):
    """Small round knob sticking out of a front face at y = face (towards -y)."""
    depth = _INSET - 0.003
    return Part(
        CYLINDER, (0.018, depth), (x, face - depth / 2 + 0.001, z), tuple(rgba), rpy=(math.pi / 2, 0, 0), collide=False
    )


def _seam_v(x, z0, z1, face, rgba):
    return _block((x - 0.003, face - 0.002, z0), (x + 0.003, face + 0.002, z1), rgba, collide=False)


def _seam_h(x0, x1, z, face, rgba):
    return _block((x0, face - 0.002, z - 0.003), (x1, face + 0.002, z + 0.003), rgba, collide=False)


def _bar_v(x, zc, length, face, rgba):
    return _block(
        (x - 0.008, face - _INSET + 0.003, zc - length / 2),
        (x + 0.008, face + 0.002, zc + length / 2),
        rgba,
        collide=False,
    )


def _bar_h(xc, z, length, face, rgba):
    return _block(
        (xc - length / 2, face - _INSET + 0.003, z - 0.008),
        (xc + length / 2, face + 0.002, z + 0.008),
        rgba,
        collide=False,
    )


def _doors(x0, x1, z0, z1, n, face, seam, metal, side="right"):
    """n side-by-side doors: seams between them, a vertical handle on each
    door's edge nearest the middle of the row (where real pairs meet); a
    single door takes its handle on ``side``. Costs 2n - 1 parts."""
    parts = []
    edges = np.linspace(x0, x1, n + 1)
    length = min(0.25, 0.5 * (z1 - z0))
    zc = z1 - length / 2 - 0.05 if z1 < 1.2 else (z0 + z1) / 2  # low cabinets: handle near the top
    for i, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        if i:
            parts.append(_seam_v(a, z0, z1, face, seam))
        right = side == "right" if n == 1 else (a + b) / 2 < (x0 + x1) / 2
        parts.append(_bar_v(b - 0.04 if right else a + 0.04, zc, length, face, metal))
    return parts


def _drawers(x0, x1, z0, z1, rows, cols, face, seam, metal, knobs=False, edges=False):
    """A grid of drawers: seams between rows and columns (and at the outer
    edges if asked), one bar handle or knob per drawer."""
    parts = []
    zs = np.linspace(z1, z0, rows + 1)
    xs = np.linspace(x0, x1, cols + 1)
    parts += [_seam_h(x0, x1, z, face, seam) for z in zs[1:-1]]
    parts += [_seam_v(x, z0, z1, face, seam) for x in (xs if edges else xs[1:-1])]
    for top, bottom in zip(zs[:-1], zs[1:], strict=True):
        for a, b in zip(xs[:-1], xs[1:], strict=True):
            zc, xc = (top + bottom) / 2, (a + b) / 2
            parts.append(_knob(xc, zc, face, metal) if knobs else _bar_h(xc, zc, min(0.3, 0.4 * (b - a)), face, metal))
    return parts


def _base_cabinet(w, d, h, top_t, body, top, metal, drawer_row=True, max_doors=4):
    """Kitchen-style base: carcass (front inset), worktop over the full
    footprint, a dark toe-kick strip, an optional drawer row over the doors.
    Costs at most 3 + 3 * max_doors parts."""
    fy, by = -d / 2, d / 2
    face = fy + _INSET
    hb = h - top_t
    seam = _shade(body, 0.55)
    parts = [
        _block((-w / 2, face, 0), (w / 2, by, hb), body),
        _block((-w / 2, fy, hb), (w / 2, by, h), top),
        _block((-w / 2 + 0.01, face - 0.003, 0), (w / 2 - 0.01, face + 0.001, 0.09), _shade(body, 0.35), collide=False),
    ]
    n = int(np.clip(round(w / 0.55), 1, max_doors))
    edges = np.linspace(-w / 2, w / 2, n + 1)
    z_doors = hb - 0.17 if drawer_row else hb - 0.01
    parts += [_seam_v(x, 0.1, hb - 0.01, face, seam) for x in edges[1:-1]]  # through doors and drawers
    length = min(0.25, 0.5 * (z_doors - 0.1))
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        right = n == 1 or (a + b) / 2 < 0  # handles where door pairs meet
        parts.append(_bar_v(b - 0.04 if right else a + 0.04, z_doors - length / 2 - 0.04, length, face, metal))
        if drawer_row:
            parts.append(_bar_h((a + b) / 2, hb - 0.085, min(0.25, 0.5 * (b - a)), face, metal))
    if drawer_row:
        parts.append(_seam_h(-w / 2, w / 2, z_doors, face, seam))
    return parts


# --------------------------------------------------------------------- kinds
# Each builder: (w, d, rng, col) -> (parts, height).


def _counter(w, d, rng, col):
    h = 0.9
    return _base_cabinet(w, d, h, 0.04, col["wood"], col["top"], col["metal"]), h


def _island(w, d, rng, col):
    h = 0.9
    parts = _base_cabinet(w, d, h, 0.04, col["wood"], col["top"], col["metal"], max_doors=3)
    # The back faces the room too: pull the carcass in there and add panel seams.
    parts[0] = _block((-w / 2, -d / 2 + _INSET, 0), (w / 2, d / 2 - _INSET, h - 0.04), col["wood"])
    back = d / 2 - _INSET
    for x in np.linspace(-w / 2, w / 2, int(np.clip(round(w / 0.6), 2, 4)) + 1)[1:-1]:
        parts.append(
            _block(
                (x - 0.003, back - 0.001, 0.1),
                (x + 0.003, back + 0.003, h - 0.06),
                _shade(col["wood"], 0.55),
                collide=False,
            )
        )
    return parts, h


def _stove(w, d, rng, col):
    h = 0.9
    fy, by = -d / 2, d / 2
    face = fy + _INSET
    steel = (0.78, 0.79, 0.80, 1.0) if rng.random() < 0.6 else (0.93, 0.93, 0.92, 1.0)
    parts = [
        _block((-w / 2, face, 0), (w / 2, by, h - 0.03), steel),
        _block((-w / 2, fy, h - 0.03), (w / 2, by, h), (0.12, 0.12, 0.13, 1.0)),
        # oven door window, handle bar, control strip with knobs
        _block(
            (-w / 2 + 0.08, face - 0.003, 0.25),
            (w / 2 - 0.08, face + 0.001, 0.6),
            (0.05, 0.05, 0.06, 1.0),
            collide=False,
        ),
        _bar_h(0, 0.68, w - 0.16, face, (0.6, 0.6, 0.62, 1.0)),
        _block(
            (-w / 2 + 0.02, face - 0.003, 0.74), (w / 2 - 0.02, face + 0.001, 0.84), _shade(steel, 0.7), collide=False
        ),
        _block(
            (-w / 2 + 0.02, face - 0.003, 0.02), (w / 2 - 0.02, face + 0.001, 0.09), _shade(steel, 0.5), collide=False
        ),
    ]
    for x in np.linspace(-w / 2 + 0.1, w / 2 - 0.1, 4):
        parts.append(_knob(x, 0.79, face, (0.1, 0.1, 0.1, 1.0)))
    r = min(0.09, w / 8, d / 8)
    for sx in (-1, 1):
        for sy in (-1, 1):
            x, y = sx * w / 4.4, sy * d / 4.4
            parts.append(_cyl(x, y, h, h + 0.012, r, _DARK))
    return parts, h


def _fridge(w, d, rng, col):
    h = float(rng.uniform(1.75, 1.9))
    fy, by = -d / 2, d / 2
    face = fy + _INSET
    body = (0.93, 0.93, 0.92, 1.0) if rng.random() < 0.5 else (0.74, 0.75, 0.77, 1.0)
    seam = _shade(body, 0.45)
    split = h * float(rng.uniform(0.6, 0.66))  # fridge below, freezer above
    hx = -w / 2 + 0.06 if rng.random() < 0.5 else w / 2 - 0.06  # hinge side varies
    handle = (0.35, 0.35, 0.37, 1.0)
    parts = [
        _block((-w / 2, face, 0), (w / 2, by, h), body),
        _seam_h(-w / 2, w / 2, split, face, seam),
        _seam_h(-w / 2, w / 2, 0.09, face, seam),
        _block(
            (-w / 2 + 0.05, face - 0.003, 0.02),
            (w / 2 - 0.05, face + 0.001, 0.08),
            (0.2, 0.2, 0.21, 1.0),
            collide=False,
        ),
        _bar_v(hx, split - 0.35, 0.5, face, handle),
        _bar_v(hx, split + 0.2, 0.28, face, handle),
    ]
    return parts, h


def _shelf(w, d, rng, col):
    h = float(rng.uniform(1.8, 2.0))
    fy, by = -d / 2, d / 2
    wood = col["wood"]
    t = 0.02  # board thickness
    recess = fy + 0.04  # books and the back of the shelf sit behind this
    inner = _shade(wood, 0.7)
    parts = [
        _block((-w / 2, fy, 0), (-w / 2 + t, by, h), wood),
        _block((w / 2 - t, fy, 0), (w / 2, by, h), wood),
        _block((-w / 2 + t, fy, h - t), (w / 2 - t, by, h), wood),
        _block((-w / 2 + t, fy, 0), (w / 2 - t, by, 0.08), wood),  # plinth: solid at the floor
        _block((-w / 2 + t, recess, 0.08), (w / 2 - t, by, h - t), inner),  # shelf interior as one block
    ]
    n_shelves = int(rng.integers(4, 6))
    levels = np.linspace(0.08, h - t, n_shelves + 1)
    parts += [
        _block((-w / 2 + t, fy, z - t / 2), (w / 2 - t, recess + 0.002, z + t / 2), wood, collide=False)
        for z in levels[1:-1]
    ]
    # Books: pybullet caps a body at 16 parts, so each is a run of same-coloured
    # books; the runs left over go one or two to a shelf.
    book_colours = [col["accent"]] + _ACCENTS + [(0.9, 0.88, 0.8, 1.0), (0.2, 0.2, 0.25, 1.0)]
    runs = _MAX_PARTS - len(parts)
    per_shelf = [runs // n_shelves + (i < runs % n_shelves) for i in range(n_shelves)]
    inner_w = w - 2 * t
    for (z0, z1), k in zip(zip(levels[:-1], levels[1:], strict=True), rng.permutation(per_shelf), strict=True):
        z0 += t / 2
        halves = [int(rng.integers(2))] if k == 1 else [0, 1]
        for q in halves:
            start = float(rng.uniform(0.0, 0.25))
            x0 = -w / 2 + t + (q + start) * inner_w / 2
            x1 = x0 + float(rng.uniform(0.55, 1.0 - start)) * inner_w / 2
            bh = float(rng.uniform(0.6, 0.85)) * (z1 - z0 - t / 2)
            parts.append(
                _block((x0, fy + 0.015, z0), (x1, recess + 0.002, z0 + bh), _pick(rng, book_colours), collide=False)
            )
    return parts, h


def _tv_stand(w, d, rng, col):
    h = float(rng.uniform(0.45, 0.55))
    fy, by = -d / 2, d / 2
    face = fy + _INSET
    wood = col["wood"]
    seam = _shade(wood, 0.55)
    parts = [
        _block((-w / 2, face, 0), (w / 2, by, h - 0.03), wood),
        _block((-w / 2, fy, h - 0.03), (w / 2, by, h), _shade(wood, 0.85)),
    ]
    n = int(np.clip(round(w / 0.5), 2, 4))
    parts += _doors(-w / 2 + 0.01, w / 2 - 0.01, 0.06, h - 0.05, n, face, seam, col["metal"])
    # The TV: a thin dark panel near the wall on a small foot; it collides so
    # pushed objects do not pass through it.
    tw = min(w * float(rng.uniform(0.6, 0.85)), 1.6)
    th = tw * 9 / 16
    ty = by - 0.08
    z0 = h + 0.06
    frame = (0.06, 0.06, 0.07, 1.0)
    parts += [
        _block((-0.12, ty - 0.08, h), (0.12, ty + 0.06, h + 0.015), frame, collide=False),
        _block((-0.03, ty - 0.01, h + 0.015), (0.03, ty + 0.02, z0 + 0.05), frame, collide=False),
        _block((-tw / 2, ty, z0), (tw / 2, ty + 0.04, z0 + th), frame),
        _block(
            (-tw / 2 + 0.015, ty - 0.002, z0 + 0.015),
            (tw / 2 - 0.015, ty + 0.001, z0 + th - 0.015),
            (0.02, 0.03, 0.06, 1.0),
            collide=False,
        ),
    ]
    return parts, h


def _carcass(w, d, h, wood, top, kick_h, kick_shade, body_inset=0.01, kick_inset=0.02):
    """A case piece's box: the body set back by _INSET behind the front, a top slab over the whole
    footprint, and a dark kick plinth under the front (cabinet, wardrobe, nightstand, dresser)."""
    fy, by = -d / 2, d / 2
    face = fy + _INSET
    return [
        _block((-w / 2 + body_inset, face, 0), (w / 2 - body_inset, by, h - top), wood),
        _block((-w / 2, fy, h - top), (w / 2, by, h), _shade(wood, 0.85)),
        _block(
            (-w / 2 + kick_inset, face - 0.003, 0),
            (w / 2 - kick_inset, face + 0.001, kick_h),
            _shade(wood, kick_shade),
            collide=False,
        ),
    ]


def _cabinet(w, d, rng, col):
    """Sideboard: doors either side of a drawer column, top slab overhangs the front."""
    h = float(rng.uniform(0.75, 0.9))
    face = -d / 2 + _INSET
    wood = col["wood"]
    seam = _shade(wood, 0.55)
    parts = _carcass(w, d, h, wood, top=0.03, kick_h=0.07, kick_shade=0.4)
    col_w = w / 3
    parts += _doors(-w / 2 + 0.01, -col_w / 2, 0.08, h - 0.05, 1, face, seam, col["metal"])
    parts += _drawers(-col_w / 2, col_w / 2, 0.08, h - 0.05, 3, 1, face, seam, col["metal"], knobs=True, edges=True)
    parts += _doors(col_w / 2, w / 2 - 0.01, 0.08, h - 0.05, 1, face, seam, col["metal"], side="left")
    return parts, h


def _fireplace(w, d, rng, col):
    h = float(rng.uniform(1.0, 1.2))
    fy, by = -d / 2, d / 2
    face = fy + 0.05  # the mantel and hearth stand proud of the chimney breast
    stone = _pick(rng, [(0.72, 0.70, 0.66, 1.0), (0.62, 0.36, 0.30, 1.0), (0.90, 0.89, 0.86, 1.0)])
    ow, oh = 0.55 * w, 0.5 * h
    parts = [
        _block((-w / 2 + 0.03, face, 0.05), (w / 2 - 0.03, by, h - 0.06), stone),
        _block((-w / 2, fy, h - 0.06), (w / 2, by, h), col["wood"]),  # mantel shelf
        _block((-w / 2, fy, 0), (w / 2, by, 0.05), _shade(stone, 0.75)),  # hearth
        _block(
            (-ow / 2, face - 0.004, 0.05), (ow / 2, face + 0.001, 0.05 + oh), (0.05, 0.04, 0.04, 1.0), collide=False
        ),
        _block(
            (-ow / 2 + 0.06, face - 0.005, 0.08),
            (ow / 2 - 0.06, face - 0.003, 0.16),
            (0.95, 0.45, 0.1, 1.0),
            collide=False,
        ),
    ]
    for x in (-ow / 5, ow / 5):
        parts.append(
            Part(
                CYLINDER,
                (0.025, ow * 0.35),
                (x, face - 0.02, 0.08),
                (0.35, 0.22, 0.12, 1.0),
                rpy=(0, math.pi / 2, 0),
                collide=False,
            )
        )
    return parts, h


def _bed(w, d, rng, col):
    fy, by = -d / 2, d / 2
    wood = col["wood"]
    frame_h, mat_h = 0.3, 0.22
    top = frame_h + mat_h
    head_h = float(rng.uniform(0.9, 1.2))
    head_t = 0.07
    sheet = _pick(rng, [(0.96, 0.96, 0.94, 1.0), (0.88, 0.90, 0.95, 1.0), (0.93, 0.90, 0.84, 1.0)])
    blanket = col["accent"]
    parts = [
        _block((-w / 2, fy, 0), (w / 2, by - head_t, frame_h), wood),
        _block((-w / 2 + 0.03, fy + 0.03, frame_h), (w / 2 - 0.03, by - head_t, top), sheet),
        _block((-w / 2, by - head_t, 0), (w / 2, by, head_h), _shade(wood, 0.9)),
        # blanket over the foot two-thirds, a little wider than the mattress, folded back at the top
        _block(
            (-w / 2 + 0.015, fy + 0.015, top - 0.15), (w / 2 - 0.015, fy + 0.66 * d, top + 0.02), blanket, collide=False
        ),
        _block(
            (-w / 2 + 0.015, fy + 0.66 * d - 0.12, top + 0.02),
            (w / 2 - 0.015, fy + 0.66 * d, top + 0.03),
            _shade(blanket, 1.3),
            collide=False,
        ),
    ]
    n_pillows = 2 if w >= 1.2 else 1
    pw = min(0.6, (w - 0.14) / n_pillows - 0.04)
    for i in range(n_pillows):
        xc = -w / 2 + (i + 0.5) * w / n_pillows
        parts.append(
            _block(
                (xc - pw / 2, by - head_t - 0.38, top),
                (xc + pw / 2, by - head_t - 0.04, top + 0.13),
                _shade(sheet, 1.05),
                collide=False,
            )
        )
    return parts, head_h


def _wardrobe(w, d, rng, col):
    h = float(rng.uniform(1.95, 2.1))
    face = -d / 2 + _INSET
    wood = col["wood"]
    # the top slab is its cornice
    parts = _carcass(w, d, h, wood, top=0.04, kick_h=0.08, kick_shade=0.45, body_inset=0, kick_inset=0.01)
    n = 3 if w > 1.4 else 2
    parts += _doors(-w / 2 + 0.01, w / 2 - 0.01, 0.09, h - 0.06, n, face, _shade(wood, 0.55), col["metal"])
    return parts, h


def _nightstand(w, d, rng, col):
    h = float(rng.uniform(0.5, 0.6))
    face = -d / 2 + _INSET
    wood = col["wood"]
    parts = _carcass(w, d, h, wood, top=0.025, kick_h=0.06, kick_shade=0.45)
    parts += _drawers(
        -w / 2 + 0.02,
        w / 2 - 0.02,
        0.07,
        h - 0.04,
        int(rng.integers(1, 3)),
        1,
        face,
        _shade(wood, 0.55),
        col["metal"],
        knobs=True,
    )
    return parts, h


def _dresser(w, d, rng, col):
    h = float(rng.uniform(0.8, 1.0))
    face = -d / 2 + _INSET
    wood = col["wood"]
    seam = _shade(wood, 0.55)
    parts = _carcass(w, d, h, wood, top=0.03, kick_h=0.07, kick_shade=0.45)
    rows = int(rng.integers(3, 5))
    cols = 2 if w > 1.1 else 1
    parts += _drawers(-w / 2 + 0.02, w / 2 - 0.02, 0.08, h - 0.045, rows, cols, face, seam, col["metal"])
    return parts, h


def _bathtub(w, d, rng, col):
    h = float(rng.uniform(0.5, 0.6))
    fy, by = -d / 2, d / 2
    shell = col["ceramic"]
    rim = 0.07
    chrome = (0.78, 0.79, 0.82, 1.0)
    fx = -w / 2 + 0.12 if rng.random() < 0.5 else w / 2 - 0.12  # tap end varies
    parts = [
        _block((-w / 2, fy, 0), (w / 2, by, h), shell),
        # inner basin look: a light-blue slab just above the rim, inset all round
        _block(
            (-w / 2 + rim, fy + rim, h - 0.004),
            (w / 2 - rim, by - rim, h + 0.004),
            (0.72, 0.86, 0.93, 1.0),
            collide=False,
        ),
        _block(
            (-w / 2 + rim + 0.05, fy + rim + 0.04, h + 0.004),
            (w / 2 - rim - 0.05, by - rim - 0.04, h + 0.006),
            (0.62, 0.80, 0.90, 1.0),
            collide=False,
        ),
        _seam_h(-w / 2 + 0.02, w / 2 - 0.02, h - 0.05, fy + 0.003, _shade(shell, 0.8)),
        _cyl(fx, by - 0.035, h, h + 0.12, 0.015, chrome),
        _block((fx - 0.012, by - 0.12, h + 0.1), (fx + 0.012, by - 0.035, h + 0.125), chrome, collide=False),
        _cyl(fx - 0.07, by - 0.035, h, h + 0.04, 0.02, chrome),
        _cyl(fx + 0.07, by - 0.035, h, h + 0.04, 0.02, chrome),
    ]
    return parts, h


def _toilet(w, d, rng, col):
    """Back-to-wall toilet: the tank/cistern box and a skirted bowl both reach
    the floor, so nothing hangs over open floor."""
    fy, by = -d / 2, d / 2
    white = col["ceramic"]
    tank_d = min(0.2, 0.3 * d)
    r = min(w / 2 - 0.01, (d - tank_d) / 2 - 0.01, 0.22)  # bowl radius; real bowls stay ~0.2 m
    tank_h = float(rng.uniform(0.75, 0.85))
    seat_z = 0.4
    bowl_y = fy + r + 0.005
    seat = _pick(rng, [white, (0.97, 0.97, 0.97, 1.0), (0.3, 0.3, 0.32, 1.0), (0.6, 0.45, 0.3, 1.0)])
    parts = [
        _cyl(0, bowl_y, 0, seat_z - 0.02, r, white, collide=True),
        _block((-r * 0.8, bowl_y, 0), (r * 0.8, by - tank_d, seat_z - 0.02), white),
        _block((-w / 2, by - tank_d, 0), (w / 2, by, tank_h), white),
        _block((-w / 2, by - tank_d, tank_h), (w / 2, by, tank_h + 0.02), _shade(white, 0.93), collide=False),  # lid
        _cyl(0, by - tank_d / 2, tank_h + 0.02, tank_h + 0.028, 0.025, (0.75, 0.76, 0.8, 1.0)),  # flush button
        _cyl(0, bowl_y, seat_z - 0.02, seat_z, r, seat),  # seat ring
        _cyl(0, bowl_y, seat_z, seat_z + 0.002, r * 0.65, (0.70, 0.82, 0.88, 1.0)),  # water in the bowl
        _block((-r * 0.8, bowl_y, seat_z - 0.02), (r * 0.8, by - tank_d, seat_z), seat, collide=False),
        # lid raised against the tank
        _block(
            (-r * 0.9, by - tank_d - 0.03, seat_z), (r * 0.9, by - tank_d - 0.005, seat_z + 0.42), seat, collide=False
        ),
    ]
    return parts, tank_h + 0.028


def _vanity(w, d, rng, col):
    h = 0.85
    fy, by = -d / 2, d / 2
    wood = col["wood"]
    parts = _base_cabinet(w, d, h, 0.04, wood, col["top"], col["metal"], drawer_row=False)
    white = col["ceramic"]
    chrome = (0.78, 0.79, 0.82, 1.0)
    bw, bd = min(0.5, w - 0.14), min(0.38, d - 0.1)
    by_c = (fy + 0.04 + by - 0.08) / 2  # basin centre, leaving room for the tap behind
    # basin: a white rim with a pale inner bowl, set into the top
    parts += [
        _block((-bw / 2, by_c - bd / 2, h), (bw / 2, by_c + bd / 2, h + 0.02), white, collide=False),
        _block(
            (-bw / 2 + 0.04, by_c - bd / 2 + 0.04, h + 0.02),
            (bw / 2 - 0.04, by_c + bd / 2 - 0.04, h + 0.024),
            (0.80, 0.88, 0.92, 1.0),
            collide=False,
        ),
        _cyl(0, by - 0.05, h, h + 0.2, 0.015, chrome),
        _block((-0.012, by_c + bd / 2 - 0.06, h + 0.175), (0.012, by - 0.05, h + 0.2), chrome, collide=False),
    ]
    # mirror just in front of the wall, above the basin
    mw = min(0.8 * w, 0.9)
    parts += [
        _block(
            (-mw / 2 - 0.03, by - 0.02, h + 0.3), (mw / 2 + 0.03, by - 0.005, h + 1.1), _shade(wood, 0.8), collide=False
        ),
        _block((-mw / 2, by - 0.024, h + 0.33), (mw / 2, by - 0.018, h + 1.07), (0.78, 0.85, 0.90, 1.0), collide=False),
    ]
    return parts, h + 1.1


def _shower(w, d, rng, col):
    """Tray, tiled back wall and a glass enclosure. The glass panels collide,
    so the inside (closed on all four sides) cannot be entered."""
    fy, by = -d / 2, d / 2
    h = 2.0
    tray_h = 0.06
    g = 0.01
    chrome = (0.78, 0.79, 0.82, 1.0)
    tile = _pick(rng, [(0.85, 0.88, 0.90, 1.0), (0.80, 0.80, 0.76, 1.0), (0.55, 0.65, 0.70, 1.0)])
    parts = [
        _block((-w / 2, fy, 0), (w / 2, by, tray_h), col["ceramic"]),
        _block((-w / 2, by - 0.02, tray_h), (w / 2, by, h), tile),
        _block((-w / 2, fy, tray_h), (-w / 2 + g, by - 0.02, h), _GLASS),
        _block((w / 2 - g, fy, tray_h), (w / 2, by - 0.02, h), _GLASS),
        _block((-w / 2 + g, fy, tray_h), (w / 2 - g, fy + g, h), _GLASS),
        _cyl(0, 0, tray_h, tray_h + 0.003, 0.04, (0.4, 0.4, 0.42, 1.0)),  # drain
        # chrome frame along the top and front corners of the glass, and the door handle
        _block((-w / 2, fy, h - 0.02), (w / 2, fy + g + 0.005, h), chrome, collide=False),
        _block((-w / 2, fy, tray_h), (-w / 2 + 0.02, fy + 0.02, h), chrome, collide=False),
        _block((w / 2 - 0.02, fy, tray_h), (w / 2, fy + 0.02, h), chrome, collide=False),
        _block((0.1, fy + g, 0.9), (0.12, fy + g + 0.02, 1.2), chrome, collide=False),
        # shower head on an arm from the tiled wall
        _block((-0.01, by - 0.25, 1.9), (0.01, by - 0.02, 1.92), chrome, collide=False),
        _cyl(0, by - 0.25, 1.86, 1.9, 0.08, chrome),
    ]
    for z in np.arange(tray_h + 0.4, h - 0.2, 0.4):  # grout lines on the back wall
        parts.append(
            _block(
                (-w / 2 + g, by - 0.021, z - 0.003),
                (w / 2 - g, by - 0.019, z + 0.003),
                _shade(tile, 0.8),
                collide=False,
            )
        )
    return parts, h


# kind -> (builder, width range, depth range); width is along the wall
_KINDS = {
    "counter": (_counter, (0.6, 2.4), (0.6, 0.65)),
    "stove": (_stove, (0.6, 0.76), (0.6, 0.65)),
    "fridge": (_fridge, (0.7, 0.9), (0.65, 0.75)),
    "island": (_island, (1.2, 2.0), (0.8, 1.0)),
    "shelf": (_shelf, (0.8, 1.2), (0.3, 0.4)),
    "tv_stand": (_tv_stand, (1.2, 1.8), (0.4, 0.5)),
    "cabinet": (_cabinet, (1.2, 1.8), (0.4, 0.5)),
    "fireplace": (_fireplace, (1.2, 1.6), (0.35, 0.5)),
    "bed": (_bed, (1.4, 1.8), (2.0, 2.1)),
    "wardrobe": (_wardrobe, (1.0, 1.6), (0.55, 0.65)),
    "nightstand": (_nightstand, (0.4, 0.55), (0.35, 0.45)),
    "dresser": (_dresser, (0.9, 1.4), (0.45, 0.55)),
    "bathtub": (_bathtub, (1.5, 1.8), (0.7, 0.8)),
    "toilet": (_toilet, (0.38, 0.45), (0.65, 0.75)),
    "vanity": (_vanity, (0.6, 1.2), (0.45, 0.55)),
    "shower": (_shower, (0.8, 1.0), (0.8, 1.0)),
}
FURNITURE_KINDS: tuple[str, ...] = tuple(_KINDS)


def _entry(kind):
    try:
        return _KINDS[kind]
    except KeyError:
        raise UsageError(f"unknown furniture kind {kind!r}; choose one of {list(FURNITURE_KINDS)}") from None


def default_size(kind: str, rng: np.random.Generator) -> tuple[float, float]:
    """(width along the wall, depth from the wall) in metres, from the kind's realistic range."""
    _, (w0, w1), (d0, d1) = _entry(kind)
    return float(rng.uniform(w0, w1)), float(rng.uniform(d0, d1))


def furniture_design(
    kind: str,
    width: float,
    depth: float,
    rng: np.random.Generator,
    palette: dict | None = None,
) -> BodyDesign:
    """A static design of ``kind`` filling the ``width`` x ``depth`` footprint.

    ``palette`` may override colours by key: "wood" (carcasses, frames),
    "top" (worktops), "accent" (blankets, books), "metal" (handles, knobs),
    "ceramic" (bathroom whites). Missing keys are drawn from ``rng``.
    ``tags`` carries the kind, footprint and overall height.
    """
    builder, (w0, _), (d0, _) = _entry(kind)
    min_w, min_d = max(0.2, _MIN_SCALE * w0), max(0.2, _MIN_SCALE * d0)  # below this the details do not fit
    if width < min_w or depth < min_d:
        raise UsageError(
            f"{kind} footprint {width:.3f} x {depth:.3f} m is too small; needs at least {min_w:.2f} x {min_d:.2f} m"
        )
    col = _palette(rng, palette)
    parts, height = builder(float(width), float(depth), rng, col)
    if len(parts) > _MAX_PARTS:  # a bug here, not the caller's: fail before pybullet crashes
        raise RuntimeError(f"{kind} design has {len(parts)} parts; build_body allows {_MAX_PARTS}")
    return BodyDesign(
        parts=tuple(parts),
        mass=0.0,
        friction=0.6,
        tags={"kind": kind, "footprint": (float(width), float(depth)), "height": float(height)},
    )
