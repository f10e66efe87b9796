"""Configuration of the world: one dataclass tree, the Hydra config group option ``world: default``.

Hydra configs are validated against these dataclasses (see
:func:`world_config_from`), so a misspelt key is an error that names the valid
keys rather than a silently ignored setting.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from cli import UsageError, checks
from sim.vocab import VARIANTS

RENDERERS = ("tiny", "egl")
PUSH_MODES = ("mass_scaled", "force")


MIN_RESOLUTION, MAX_RESOLUTION = 16, 1024  # pixels a side


@dataclass
class CameraConfig:
    resolution: int = 224  # square images, as in the paper
    fov_deg: float = 90.0
    height_m: float = 1.5  # camera height above the floor
    near_m: float = 0.05
    far_m: float = 20.0
    renderer: str = "tiny"  # "tiny": pybullet's CPU TinyRenderer; "egl": hardware OpenGL (needs a GPU)
    shadows: bool = False

    def __post_init__(self):
        self.check()

    def check(self) -> None:
        """This group's ranges (``validate`` checks them again, after any change in place); the resolution is
        checked by ``validate`` and by the command whose ``resolution`` it follows, in that command's words."""
        checks.number("world.camera.fov_deg", self.fov_deg, 0, 180, True, True, why=" degrees (the paper: 90)")
        checks.number("world.camera.height_m", self.height_m, 0, low_open=True)
        checks.number("world.camera.near_m", self.near_m, 0, low_open=True)
        checks.number("world.camera.far_m", self.far_m, 0, low_open=True)


@dataclass
class AgentConfig:
    radius_m: float = 0.2
    height_m: float = 1.5  # collision cylinder height
    start_horizon_deg: float = 30.0  # looking down a little, so objects on the floor are in view

    def __post_init__(self):
        self.check()

    def check(self) -> None:
        checks.number("world.agent.radius_m", self.radius_m, 0, low_open=True)
        checks.number("world.agent.height_m", self.height_m, 0, low_open=True)
        checks.number("world.agent.start_horizon_deg", self.start_horizon_deg, -90, 90)


@dataclass
class ActionConfig:
    move_m: float = 0.25  # must equal the grid cell so the agent stays on cells
    look_deg: float = 30.0
    horizon_min_deg: float = -30.0
    horizon_max_deg: float = 60.0
    reach_m: float = 1.25  # visibility / push distance, horizontal from the agent's centre
    min_visible_pixels: int = 1  # an object with fewer pixels than this is not visible
    # The paper says "100 newtons"; the public implementation multiplies by the
    # object's mass, so every object gets the same change of velocity. We keep
    # that as the default ("mass_scaled") and offer the literal reading ("force").
    push_mode: str = "mass_scaled"
    push_force_n: float = 100.0  # per kg in mass_scaled mode
    push_duration_s: float = 0.02  # the force acts for one Unity fixed step in AI2-THOR

    def __post_init__(self):
        self.check()

    def check(self) -> None:
        checks.number("world.actions.move_m", self.move_m, 0, low_open=True)
        checks.number("world.actions.look_deg", self.look_deg, 0, 90, low_open=True)
        checks.number("world.actions.horizon_min_deg", self.horizon_min_deg, -90, 90)
        checks.number("world.actions.horizon_max_deg", self.horizon_max_deg, -90, 90)
        if self.horizon_min_deg > self.horizon_max_deg:
            raise UsageError(
                f"world.actions.horizon_min_deg={self.horizon_min_deg} is above world.actions.horizon_max_deg="
                f"{self.horizon_max_deg}; need min <= max"
            )
        checks.number("world.actions.reach_m", self.reach_m, 0, low_open=True)
        checks.whole("world.actions.min_visible_pixels", self.min_visible_pixels, 1)
        checks.number("world.actions.push_force_n", self.push_force_n, 0, low_open=True)
        checks.number("world.actions.push_duration_s", self.push_duration_s, 0, low_open=True)


@dataclass
class PhysicsConfig:
    timestep_s: float = 1.0 / 60.0  # Unity (AI2-THOR) steps at 50 Hz; slide distances match 1/120 within 1 cm
    solver_iterations: int = 10
    settle_max_s: float = 3.0  # bound on simulated time after a push
    settle_check_every: int = 4  # physics steps between rest checks
    rest_linear_mps: float = 0.02
    rest_angular_rps: float = 0.1
    escape_margin_m: float = 0.05  # how far outside the room counts as an anomaly
    floor_sink_m: float = 0.005  # an object's lowest point this far below the floor is an anomaly
    penetration_m: float = 0.01  # two bodies overlapping this deep (pybullet contact distance) is one too
    sleeping: bool = True

    def __post_init__(self):
        self.check()

    def check(self) -> None:
        checks.number("world.physics.timestep_s", self.timestep_s, 0, 0.1, low_open=True, why=" s (60 Hz: 0.0167)")
        checks.whole("world.physics.solver_iterations", self.solver_iterations, 1)
        checks.number("world.physics.settle_max_s", self.settle_max_s, 0, low_open=True)
        checks.whole("world.physics.settle_check_every", self.settle_check_every, 1)
        for key in ("rest_linear_mps", "rest_angular_rps", "escape_margin_m", "floor_sink_m", "penetration_m"):
            checks.number(f"world.physics.{key}", getattr(self, key), 0)


@dataclass
class WorldConfig:
    camera: CameraConfig = field(default_factory=CameraConfig)
    agent: AgentConfig = field(default_factory=AgentConfig)
    actions: ActionConfig = field(default_factory=ActionConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    grid_m: float = 0.25

    def __post_init__(self):
        self.validate(resolution=False)  # the command whose `resolution` it follows checks that, in its words

    def validate(self, resolution: bool = True) -> WorldConfig:
        """Check every group's ranges and the cross-field rules; raise a UsageError saying what to change."""
        for group in (self.camera, self.agent, self.actions, self.physics):
            if hasattr(group, "check"):  # (a dict here is an unconverted node: world_config_from converts it)
                group.check()
        checks.number("world.grid_m", self.grid_m, 0, low_open=True)
        checks.note("world.camera.renderer", " \\| ".join(RENDERERS))
        checks.note("world.actions.push_mode", " \\| ".join(PUSH_MODES))
        checks.note("world.camera.resolution", f"an integer from {MIN_RESOLUTION} to {MAX_RESOLUTION}")
        if self.camera.renderer not in RENDERERS:
            raise UsageError(f"world.camera.renderer={self.camera.renderer!r}; valid choices: {', '.join(RENDERERS)}")
        if self.actions.push_mode not in PUSH_MODES:
            raise UsageError(
                f"world.actions.push_mode={self.actions.push_mode!r}; valid choices: {', '.join(PUSH_MODES)}"
            )
        if resolution and not MIN_RESOLUTION <= self.camera.resolution <= MAX_RESOLUTION:
            raise UsageError(
                f"world.camera.resolution={self.camera.resolution}; must be {MIN_RESOLUTION} to {MAX_RESOLUTION} "
                "pixels "
                "(beyond that a frame buffer, a shard's rows and a rollout's images outgrow this machine's memory)"
            )
        if not 0 < self.camera.fov_deg < 180:
            raise UsageError(f"world.camera.fov_deg={self.camera.fov_deg}; must be in (0, 180) degrees (the paper: 90)")
        if not 0 < self.camera.near_m < self.camera.far_m:
            raise UsageError(
                f"world.camera.near_m={self.camera.near_m}, far_m={self.camera.far_m}; need 0 < near_m < far_m"
            )
        if abs(self.actions.move_m - self.grid_m) > 1e-9:
            raise UsageError(
                f"world.actions.move_m={self.actions.move_m} must equal world.grid_m={self.grid_m} so the agent stays "
                "on grid cells"
            )
        if not self.actions.horizon_min_deg <= self.agent.start_horizon_deg <= self.actions.horizon_max_deg:
            raise UsageError(
                "world.agent.start_horizon_deg must lie within [world.actions.horizon_min_deg, "
                "world.actions.horizon_max_deg]"
            )
        if self.agent.radius_m <= 0 or self.agent.radius_m >= 2 * self.grid_m:
            raise UsageError(f"world.agent.radius_m={self.agent.radius_m} must be in (0, {2 * self.grid_m})")
        return self


@dataclass
class ShowConfig:
    """Every setting of ``python -m sim.show`` (conf/show.yaml composes it)."""

    scene: str = "kitchen_01"  # a scene name: <room type>_<01..30>
    out: str = "view.png"  # the contact sheet (.png or .jpg)
    objects: int = 6  # movable objects spawned near the agent
    variants: list[int] = field(default_factory=lambda: list(VARIANTS))  # which of each category's variants
    seed: int = 0  # the objects' draw
    world: WorldConfig = field(default_factory=WorldConfig)  # camera, actions, physics


def _register() -> None:
    """``world: default`` in a config's defaults list means this dataclass (no YAML copy of it); the
    schema of conf/show.yaml."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(group="world", name="default", node=WorldConfig)
    ConfigStore.instance().store(name="show_schema", node=ShowConfig)


_register()


def world_config_from(node) -> WorldConfig:
    """A validated WorldConfig from a Hydra/OmegaConf node or a plain dict.

    Unknown keys are an error naming the keys that exist at that level.
    """
    from omegaconf import OmegaConf
    from omegaconf.errors import ConfigKeyError

    schema = OmegaConf.structured(WorldConfig)
    try:
        merged = OmegaConf.merge(
            schema, OmegaConf.create(OmegaConf.to_container(node) if OmegaConf.is_config(node) else node)
        )
    except ConfigKeyError as err:
        parent = err.full_key.rpartition(".")[0]
        valid = OmegaConf.select(schema, parent) if parent else schema
        raise UsageError(
            f"unknown world setting {err.full_key!r}; valid keys here: {', '.join(valid.keys())}"
        ) from None
    return OmegaConf.to_object(merged).validate()
