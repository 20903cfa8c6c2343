"""Every setting of the simulated robot experiment, one frozen dataclass per part, SI units.

The ``sim`` config node (conf/sim/*.yaml) maps onto ``SimConfig``: ``camera``, ``lighting``,
``gripper``, ``motion`` (the grasp protocol), ``physics`` (time step, friction, masses) and
``world`` (object sizes and placement, clutter, textures). ``SimConfig.from_mapping`` refuses unknown keys and
out-of-range values with an error naming the key (``sim.gripper.max_opening: ...``);
``to_dict()`` is what every result file records. Ranges are ``[low, high]`` pairs drawn
uniformly per scene.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, is_dataclass

SCENE_KINDS = ("single", "clutter")
OBJECT_SPLITS = ("test", "train")
LIGHTING_HOW = ("image_model", "dim_scene")
CROPS = ("depth_center", "mask_center", "image_center")


class SimConfigError(ValueError):
    """A bad ``sim.*`` setting; the message names the key."""


def _check(key: str, ok: bool, problem: str, value) -> None:
    if not ok:
        raise SimConfigError(f"{key}: {problem}, got {value!r}")


def _range(key: str, value, low: float = -math.inf, high: float = math.inf) -> None:
    ok = (
        isinstance(value, tuple)
        and len(value) == 2
        and all(isinstance(v, (int, float)) and math.isfinite(v) for v in value)
        and low <= value[0] <= value[1] <= high
    )
    _check(key, ok, f"must be a pair [low, high] with {low} <= low <= high <= {high}", value)


def _positive(key: str, value) -> None:
    _check(key, isinstance(value, (int, float)) and value > 0, "must be > 0", value)


def _non_negative(key: str, value) -> None:
    _check(key, isinstance(value, (int, float)) and value >= 0, "must be >= 0", value)


def _numbers(cfg, prefix: str, may_be_zero: tuple[str, ...] = ()) -> None:
    """Every field of the dataclass ``cfg`` > 0, those in ``may_be_zero`` >= 0."""
    for f in fields(cfg):
        check = _non_negative if f.name in may_be_zero else _positive
        check(f"{prefix}.{f.name}", getattr(cfg, f.name))


@dataclass(frozen=True)
class CameraConfig:
    """A RealSense D435-like pinhole camera above the table centre, looking down.

    ``cx``/``cy`` None: the image centre ((W - 1) / 2, (H - 1) / 2; pixel centres are integers).
    ``distance``: camera height above the table (m) along the optical axis, per scene; ``tilt_deg``
    rotates the camera about its x axis (the view leans forward), per scene. Depth noise
    (structured light): Gaussian with std ``noise_std_at_1m * z^2``, quantised to ``quantization``
    m, holes (0) at depth jumps over ``edge_jump`` m (widened by ``edge_hole_px``) and a random
    ``dropout`` fraction of pixels.
    """

    width: int = 640
    height: int = 480
    fx: float = 615.0
    fy: float = 615.0
    cx: float | None = None
    cy: float | None = None
    distance: tuple[float, float] = (0.5, 0.7)
    tilt_deg: tuple[float, float] = (0.0, 0.0)
    near: float = 0.05
    far: float = 3.0
    depth_noise: bool = True
    noise_std_at_1m: float = 0.002
    quantization: float = 0.001
    edge_jump: float = 0.01
    edge_hole_px: int = 1
    dropout: float = 0.002

    def validate(self, prefix: str = "sim.camera") -> None:
        for key in ("width", "height"):
            value = getattr(self, key)
            _check(
                f"{prefix}.{key}", isinstance(value, int) and value >= 16, "must be >= 16", value
            )
        for key in ("fx", "fy", "near", "far", "quantization"):
            _positive(f"{prefix}.{key}", getattr(self, key))
        _check(f"{prefix}.far", self.far > self.near, "must exceed near", self.far)
        _range(f"{prefix}.distance", self.distance, self.near, self.far)
        _range(f"{prefix}.tilt_deg", self.tilt_deg, -45.0, 45.0)
        for key in ("noise_std_at_1m", "edge_jump", "edge_hole_px"):
            _non_negative(f"{prefix}.{key}", getattr(self, key))
        _check(f"{prefix}.dropout", 0 <= self.dropout < 1, "must be in [0, 1)", self.dropout)


@dataclass(frozen=True)
class LightingConfig:
    """The renderer's light (ER_TINY_RENDERER): coefficient ranges drawn per scene.

    ``how``: ``image_model`` renders a normally lit scene and applies the ``lowlight`` node to the
    image (the paper's model); ``dim_scene`` multiplies the ambient, diffuse and specular
    coefficients by ``lowlight.light_level`` and then adds the physical sensor's noise
    (``darken_physical`` at light level 1 on the dim render): needs ``lowlight.mode=physical``.
    """

    how: str = "image_model"
    ambient: tuple[float, float] = (0.45, 0.65)
    diffuse: tuple[float, float] = (0.35, 0.55)
    specular: tuple[float, float] = (0.05, 0.2)
    elevation_deg: tuple[float, float] = (45.0, 80.0)
    shadow: bool = True

    def validate(self, prefix: str = "sim.lighting") -> None:
        _check(
            f"{prefix}.how", self.how in LIGHTING_HOW, f"must be one of {LIGHTING_HOW}", self.how
        )
        for key in ("ambient", "diffuse", "specular"):
            _range(f"{prefix}.{key}", getattr(self, key), 0.0, 2.0)
        _range(f"{prefix}.elevation_deg", self.elevation_deg, 5.0, 90.0)


@dataclass(frozen=True)
class GripperConfig:
    """A two-finger parallel gripper (own URDF: a palm and two prismatic box fingers, coupled).

    Openings are between the finger pads' inner faces (m); ``grip_force`` (N) limits the finger
    motors; friction values are set with ``changeDynamics`` on both fingers.
    """

    max_opening: float = 0.10
    min_opening: float = 0.01
    finger_thickness: float = 0.01
    finger_width: float = 0.02
    finger_length: float = 0.06
    palm_height: float = 0.02
    palm_mass: float = 0.3
    finger_mass: float = 0.03
    grip_force: float = 20.0
    close_speed: float = 0.1
    hold_force: float = 300.0
    lateral_friction: float = 1.0
    spinning_friction: float = 0.002
    rolling_friction: float = 0.0

    def validate(self, prefix: str = "sim.gripper") -> None:
        _numbers(self, prefix, may_be_zero=("rolling_friction", "spinning_friction"))
        _check(
            f"{prefix}.max_opening",
            self.max_opening > self.min_opening,
            "must exceed min_opening",
            self.max_opening,
        )


@dataclass(frozen=True)
class MotionConfig:
    """The grasp protocol: approach from above, close, lift, hold and shake.

    The fingertips go to ``grasp_depth`` below the surface seen at the grasp centre, but no lower
    than ``table_clearance`` above the table. The approach is force-guarded: it stops at the first
    gripper-object contact over ``contact_stop_force`` N; an approach that moved an object by more
    than ``collision_displacement`` m or tilted it by more than ``collision_tilt_deg`` disturbed
    it (a failed grasp that did is a collision).
    Success: after lifting ``lift_height`` m, shaking (``shake_amplitude`` m at
    ``shake_frequency`` Hz, a circle in the horizontal plane, for ``shake_time`` s) and holding
    still ``hold_time`` s, the object touches both finger pads and its lowest point is at least
    ``lifted_height`` m above the table.
    """

    approach_height: float = 0.15
    approach_speed: float = 0.15
    grasp_depth: float = 0.02
    table_clearance: float = 0.005
    contact_stop_force: float = 0.5
    collision_displacement: float = 0.01
    collision_tilt_deg: float = 15.0
    close_time: float = 0.6
    lift_height: float = 0.15
    lift_speed: float = 0.15
    shake_time: float = 1.0
    shake_amplitude: float = 0.02
    shake_frequency: float = 2.0
    hold_time: float = 0.25
    lifted_height: float = 0.05
    depth_window_px: int = 5

    def validate(self, prefix: str = "sim.motion") -> None:
        _numbers(self, prefix, ("shake_time", "shake_amplitude", "hold_time", "table_clearance"))
        _check(
            f"{prefix}.lifted_height",
            self.lifted_height < self.lift_height,
            "must be below lift_height",
            self.lifted_height,
        )


@dataclass(frozen=True)
class PhysicsConfig:
    """Bullet settings. Friction is Bullet's product of the two bodies' coefficients."""

    time_step: float = 1.0 / 240.0
    solver_iterations: int = 150
    gravity: float = 9.81
    settle_time: float = 1.0
    object_mass: tuple[float, float] = (0.05, 0.25)
    object_lateral_friction: float = 0.8
    object_spinning_friction: float = 0.001
    object_rolling_friction: float = 0.0001
    table_lateral_friction: float = 0.6

    def validate(self, prefix: str = "sim.physics") -> None:
        for key in ("time_step", "solver_iterations", "gravity", "settle_time"):
            _positive(f"{prefix}.{key}", getattr(self, key))
        _range(f"{prefix}.object_mass", self.object_mass, 1e-3, 10.0)
        for key in (
            "object_lateral_friction",
            "object_spinning_friction",
            "object_rolling_friction",
            "table_lateral_friction",
        ):
            _non_negative(f"{prefix}.{key}", getattr(self, key))


@dataclass(frozen=True)
class WorldConfig:
    """What is on the table and where (``sim.world``).

    ``size``: the object's largest extent after scaling (m), drawn per scene: every object fits
    the gripper's opening in any direction (random_urdfs span 1.6-21 cm unscaled).
    ``min_aspect``: objects whose smallest / largest extent is below this are left out of the
    catalogue (flat chips the fingers cannot reach under). ``place_radius``: single objects land
    within this distance of the table centre (m); ``clutter_area``: the tray-sized square (side, m)
    clutter objects are dropped into. ``everyday``: add pybullet_data's everyday objects (mug,
    duck, lego, jenga block, teddy) to the catalogue.
    """

    size: tuple[float, float] = (0.05, 0.09)
    min_aspect: float = 0.15
    place_radius: float = 0.04
    drop_height: tuple[float, float] = (0.02, 0.08)
    clutter_count: tuple[int, int] = (3, 6)
    clutter_area: float = 0.22
    textures: bool = True
    everyday: bool = True

    def validate(self, prefix: str = "sim.world") -> None:
        _range(f"{prefix}.size", self.size, 0.01, 0.3)
        _check(
            f"{prefix}.min_aspect", 0 <= self.min_aspect < 1, "must be in [0, 1)", self.min_aspect
        )
        _non_negative(f"{prefix}.place_radius", self.place_radius)
        _range(f"{prefix}.drop_height", self.drop_height, 0.0, 0.5)
        _range(f"{prefix}.clutter_count", self.clutter_count, 1, 12)
        _check(
            f"{prefix}.clutter_count",
            all(float(v).is_integer() for v in self.clutter_count),
            "must be whole numbers",
            self.clutter_count,
        )
        _positive(f"{prefix}.clutter_area", self.clutter_area)


@dataclass(frozen=True)
class SimConfig:
    """All parts together (see each part's docstring)."""

    camera: CameraConfig = field(default_factory=CameraConfig)
    lighting: LightingConfig = field(default_factory=LightingConfig)
    gripper: GripperConfig = field(default_factory=GripperConfig)
    motion: MotionConfig = field(default_factory=MotionConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    world: WorldConfig = field(default_factory=WorldConfig)

    @classmethod
    def from_mapping(cls, node: Mapping | None, prefix: str = "sim") -> SimConfig:
        """Build from a (nested) dict / DictConfig; missing keys keep their defaults."""
        config = _build(cls, dict(node or {}), prefix)
        config.validate(prefix)
        return config

    def validate(self, prefix: str = "sim") -> None:
        for f in fields(self):
            getattr(self, f.name).validate(f"{prefix}.{f.name}")
        motion, gripper = self.motion, self.gripper
        _check(
            f"{prefix}.motion.grasp_depth",
            motion.grasp_depth < gripper.finger_length,
            f"must be shorter than the fingers (sim.gripper.finger_length={gripper.finger_length})",
            motion.grasp_depth,
        )

    def to_dict(self) -> dict:
        return asdict(self)


def _build(cls, values: dict, prefix: str):
    """``cls(**values)`` with nested dataclasses built recursively and lists turned into tuples."""
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(values) - set(known))
    if unknown:
        raise SimConfigError(
            f"{prefix}: unknown key(s) {unknown}; known: {', '.join(sorted(known))}"
        )
    kwargs = {}
    for name, value in values.items():
        default = known[name].default_factory() if callable(known[name].default_factory) else None
        if is_dataclass(default):
            if value is None:
                continue
            if not isinstance(value, Mapping):
                raise SimConfigError(f"{prefix}.{name}: must be a mapping, got {value!r}")
            kwargs[name] = _build(type(default), dict(value), f"{prefix}.{name}")
        elif isinstance(value, (list, tuple)):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return cls(**kwargs)
