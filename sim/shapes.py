"""Primitive parts and how they become pybullet bodies.

Objects and furniture are described as a list of :class:`Part` (boxes,
cylinders, spheres) in a *design frame* whose z = 0 is the floor contact and
whose origin is the footprint centre. :func:`build_body` turns such a list into
one pybullet body with a compound collision shape, a coloured compound visual
shape, and a centre of mass and inertia computed from the parts. One body per
object keeps segmentation simple: every pixel of an object carries one id.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cli import UsageError
from sim._pybullet import pb

BOX, CYLINDER, SPHERE = "box", "cylinder", "sphere"
_PB_TYPE = {BOX: pb.GEOM_BOX, CYLINDER: pb.GEOM_CYLINDER, SPHERE: pb.GEOM_SPHERE}
# pybullet's compound shapes hold at most 16 children (MAX_COMPOUND_COLLISION_SHAPES);
# more crashes the process instead of raising, so we check first.
MAX_PARTS = 16


@dataclass(frozen=True)
class Part:
    """One primitive of an object, in the design frame (metres, z up, floor at 0).

    size: box -> full extents (x, y, z); cylinder -> (radius, height) along its
    local z; sphere -> (radius,). ``rpy`` rotates the part about its own centre.
    ``collide=False`` parts are drawn but not simulated (small details).
    """

    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    collide: bool = True

    def __post_init__(self):
        if self.kind not in _PB_TYPE:
            raise UsageError(f"unknown part kind {self.kind!r}; choose one of {sorted(_PB_TYPE)}")
        want = {BOX: 3, CYLINDER: 2, SPHERE: 1}[self.kind]
        if len(self.size) != want or min(self.size) <= 0:
            raise UsageError(f"{self.kind} needs {want} positive sizes, got {self.size}")

    @property
    def volume(self) -> float:
        if self.kind == BOX:
            return float(np.prod(self.size))
        if self.kind == CYLINDER:
            return math.pi * self.size[0] ** 2 * self.size[1]
        return 4.0 / 3.0 * math.pi * self.size[0] ** 3

    def half_extents_local(self) -> np.ndarray:
        """Half extents of the part's own bounding box, before ``rpy``."""
        if self.kind == BOX:
            return np.asarray(self.size) / 2
        if self.kind == CYLINDER:
            r, h = self.size
            return np.array([r, r, h / 2])
        return np.full(3, self.size[0])

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounds of the rotated part in the design frame."""
        rot = np.asarray(pb.getMatrixFromQuaternion(pb.getQuaternionFromEuler(self.rpy))).reshape(3, 3)
        half = np.abs(rot) @ self.half_extents_local()
        c = np.asarray(self.pos)
        return c - half, c + half


@dataclass(frozen=True)
class BodyDesign:
    """Parts plus the physical constants of one body."""

    parts: tuple[Part, ...]
    mass: float = 0.0  # 0 makes a static (fixed) body
    friction: float = 0.6
    rolling_friction: float = 0.002
    restitution: float = 0.0
    tags: dict = field(default_factory=dict)

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        lows, highs = zip(*(p.aabb() for p in self.parts))
        return np.min(lows, axis=0), np.max(highs, axis=0)

    def center_of_mass(self) -> np.ndarray:
        """Volume-weighted centroid of the colliding parts (uniform density)."""
        solid = [p for p in self.parts if p.collide]
        vols = np.array([p.volume for p in solid])
        pos = np.array([p.pos for p in solid])
        return (vols[:, None] * pos).sum(0) / vols.sum()

    def inertia_diagonal(self, com: np.ndarray) -> np.ndarray:
        """Principal-axis approximation: each part as a solid box of its bounds,
        moved to the centre of mass with the parallel-axis theorem."""
        solid = [p for p in self.parts if p.collide]
        vols = np.array([p.volume for p in solid])
        masses = self.mass * vols / vols.sum()
        inertia = np.zeros(3)
        for m, part in zip(masses, solid):
            lo, hi = part.aabb()
            ext = hi - lo
            own = m / 12.0 * np.array([ext[1] ** 2 + ext[2] ** 2, ext[0] ** 2 + ext[2] ** 2, ext[0] ** 2 + ext[1] ** 2])
            d = np.asarray(part.pos) - com
            inertia += own + m * np.array([d[1] ** 2 + d[2] ** 2, d[0] ** 2 + d[2] ** 2, d[0] ** 2 + d[1] ** 2])
        return inertia


def _shape_arrays(parts, offset):
    kw = dict(shapeTypes=[], halfExtents=[], radii=[], lengths=[], positions=[], orientations=[])
    for part in parts:
        kw["shapeTypes"].append(_PB_TYPE[part.kind])
        kw["halfExtents"].append(list(np.asarray(part.size) / 2) if part.kind == BOX else [0.0, 0.0, 0.0])
        kw["radii"].append(part.size[0] if part.kind != BOX else 0.0)
        kw["lengths"].append(part.size[1] if part.kind == CYLINDER else 0.0)
        kw["positions"].append(list(np.asarray(part.pos) - offset))
        kw["orientations"].append(list(pb.getQuaternionFromEuler(part.rpy)))
    return kw


def build_body(
    client: int,
    design: BodyDesign,
    position=(0.0, 0.0, 0.0),
    orientation=(0.0, 0.0, 0.0, 1.0),
    *,
    sleeping: bool = True,
) -> tuple[int, np.ndarray]:
    """Create one pybullet body from a design.

    The body frame is put at the centre of mass, so the pose pybullet reports is
    the object's pose without any inertial-frame offset. ``position`` is where the
    *design origin* (footprint centre on the floor) goes. Returns the body id and
    the design-frame centre of mass (its z is the spawn height above the floor).
    """
    solid = [p for p in design.parts if p.collide]
    if len(design.parts) > MAX_PARTS or not solid:
        raise UsageError(
            f"a body needs 1..{MAX_PARTS} parts with at least one colliding; got {len(design.parts)} parts"
        )
    com = design.center_of_mass() if design.mass > 0 else np.zeros(3)
    col = _shape_arrays(solid, com)
    vis = _shape_arrays(design.parts, com)
    col_id = pb.createCollisionShapeArray(
        shapeTypes=col["shapeTypes"],
        halfExtents=col["halfExtents"],
        radii=col["radii"],
        lengths=col["lengths"],
        collisionFramePositions=col["positions"],
        collisionFrameOrientations=col["orientations"],
        physicsClientId=client,
    )
    vis_id = pb.createVisualShapeArray(
        shapeTypes=vis["shapeTypes"],
        halfExtents=vis["halfExtents"],
        radii=vis["radii"],
        lengths=vis["lengths"],
        visualFramePositions=vis["positions"],
        visualFrameOrientations=vis["orientations"],
        rgbaColors=[list(p.rgba) for p in design.parts],
        physicsClientId=client,
    )
    rot = np.asarray(pb.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    body = pb.createMultiBody(
        baseMass=design.mass,
        baseCollisionShapeIndex=col_id,
        baseVisualShapeIndex=vis_id,
        basePosition=list(np.asarray(position) + rot @ com),
        baseOrientation=list(orientation),
        physicsClientId=client,
    )
    dyn = dict(
        lateralFriction=design.friction,
        rollingFriction=design.rolling_friction,
        spinningFriction=design.rolling_friction,
        restitution=design.restitution,
    )
    if design.mass > 0:
        dyn["localInertiaDiagonal"] = list(design.inertia_diagonal(com))
        if sleeping:
            dyn["activationState"] = pb.ACTIVATION_STATE_ENABLE_SLEEPING
    pb.changeDynamics(body, -1, physicsClientId=client, **dyn)
    return body, com


def split_static(design: BodyDesign) -> list[BodyDesign]:
    """Split a static design into bodies of at most MAX_PARTS parts each.

    Static furniture may have many decorative parts; since it never moves, it
    can be several bodies. Each chunk keeps at least one colliding part.
    """
    if design.mass > 0:
        raise UsageError("only static (mass 0) designs can be split into several bodies")
    parts = sorted(design.parts, key=lambda p: not p.collide)  # colliding parts first
    chunks = [parts[i : i + MAX_PARTS] for i in range(0, len(parts), MAX_PARTS)]
    for chunk in chunks[1:]:
        if not any(p.collide for p in chunk):
            # a tiny invisible collider keeps pybullet happy for detail-only chunks
            anchor = chunk[0]
            chunk[0] = Part(anchor.kind, anchor.size, anchor.pos, anchor.rgba, anchor.rpy, collide=True)
    return [BodyDesign(tuple(c), 0.0, design.friction, design.rolling_friction, design.restitution) for c in chunks]


def lowest_point(design: BodyDesign, position, orientation) -> float:
    """World z of the lowest point of a body's colliding parts at a pose.

    ``position`` is the body frame's (the centre of mass, as pybullet reports it).
    Exact for boxes, cylinders and spheres; no contact margin as in pybullet's AABBs.
    """
    com = design.center_of_mass() if design.mass > 0 else np.zeros(3)
    body_rot = np.asarray(pb.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    lowest = np.inf
    for part in design.parts:
        if not part.collide:
            continue
        centre_z = position[2] + body_rot[2] @ (np.asarray(part.pos) - com)
        up = body_rot[2] @ np.asarray(pb.getMatrixFromQuaternion(pb.getQuaternionFromEuler(part.rpy))).reshape(3, 3)
        if part.kind == BOX:  # up[j]: how much the part's axis j points up
            reach = float(np.abs(up) @ (np.asarray(part.size) / 2))
        elif part.kind == CYLINDER:
            r, h = part.size
            reach = abs(up[2]) * h / 2 + r * math.sqrt(max(0.0, 1.0 - up[2] ** 2))
        else:
            reach = part.size[0]
        lowest = min(lowest, centre_z - reach)
    return float(lowest)
