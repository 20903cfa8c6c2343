"""Scenes: what is drawn for one trial (``SceneSpec``, from a seed) and the pybullet world it is
built in (``World``).

A scene is a table (a large box, its top at z = 0, coloured and textured), one object
(``single``: within ``world.place_radius`` of the table centre) or several (``clutter``: dropped
into a ``world.clutter_area`` square, like a tray), a camera distance and tilt and a light.
Objects fall from a small height in a uniformly random orientation and settle: their resting
pose is physical, not chosen. Every draw comes from the one ``numpy.random.Generator`` passed to
``sample_scene`` in a fixed order, and the world is rebuilt from scratch for every scene
(``resetSimulation``; fixed time step; ``deterministicOverlappingPairs=1``), so a seed gives the
same scene, the same settled poses and the same images in any process.
"""

from __future__ import annotations

import colorsys
import math
import zlib
from dataclasses import asdict, dataclass

import numpy as np
import pybullet as p

from vergnet.sim.camera import Camera, Light
from vergnet.sim.config import SimConfig
from vergnet.sim.objects import asset, load_object
from vergnet.sim.textures import OBJECT_PATTERNS, TABLE_PATTERNS, TextureBank

TABLE_HALF = 0.75  # m: the table top is 1.5 m square, wider than any camera view here
TABLE_TILE = 0.25  # m per table texture repeat
SETTLE_SPEED = 0.005  # m/s: settling ends when every object moves slower than this ...
SETTLE_SPIN = 0.05  # rad/s ... and turns slower than this


def scene_rng(seed: int, *keys: str | int) -> np.random.Generator:
    """A generator that depends only on ``seed`` and the keys (strings hashed with crc32): the
    scene of trial (object, index) is the same whichever model runs it and in which process."""
    words = [int(seed) & 0xFFFFFFFF]
    for key in keys:
        words.append(zlib.crc32(key.encode()) if isinstance(key, str) else int(key) & 0xFFFFFFFF)
    return np.random.default_rng(words)


@dataclass(frozen=True)
class PlacedObject:
    """One object of a scene: catalogue id, scale factor (times the mesh's own scale), mass (kg),
    RGBA colour, texture pattern, the drop position of its centre (m; in clutter, z is above
    the pile of the objects dropped before it) and orientation (quaternion xyzw)."""

    object_id: str
    scale: float
    mass: float
    color: tuple[float, float, float, float]
    texture: str
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]


@dataclass(frozen=True)
class SceneSpec:
    """Everything drawn for one scene (JSON-ready through ``to_dict``)."""

    kind: str
    objects: tuple[PlacedObject, ...]
    camera_distance: float
    camera_tilt_deg: float
    light: Light
    table_color: tuple[float, float, float, float]
    table_texture: str

    def to_dict(self) -> dict:
        out = asdict(self)
        out["light"] = self.light.to_dict()
        return out


def _uniform(rng: np.random.Generator, pair) -> float:
    return float(rng.uniform(pair[0], pair[1])) if pair[1] > pair[0] else float(pair[0])


def _random_quaternion(rng: np.random.Generator) -> tuple[float, float, float, float]:
    """Uniform on SO(3) (Shoemake's method), xyzw."""
    u1, u2, u3 = rng.random(3)
    a, b = math.sqrt(1 - u1), math.sqrt(u1)
    return (
        a * math.sin(2 * math.pi * u2),
        a * math.cos(2 * math.pi * u2),
        b * math.sin(2 * math.pi * u3),
        b * math.cos(2 * math.pi * u3),
    )


def _object_color(rng: np.random.Generator) -> tuple[float, float, float, float]:
    h, s, v = rng.random(), rng.uniform(0.25, 0.9), rng.uniform(0.35, 1.0)
    return (*colorsys.hsv_to_rgb(h, s, v), 1.0)


def sample_scene(
    config: SimConfig, kind: str, object_ids: list[str], rng: np.random.Generator
) -> SceneSpec:
    """Draw a scene of ``kind`` ("single": ``object_ids`` has one id; "clutter": all of them)."""
    if kind not in ("single", "clutter"):
        raise ValueError(f"sim.scene must be 'single' or 'clutter', got {kind!r}")
    sc, textures = config.world, config.world.textures
    placed = []
    for object_id in object_ids:
        entry = asset(object_id)
        size = _uniform(rng, sc.size)
        scale = size / max(entry.extents)
        radius = 0.5 * scale * math.hypot(*entry.extents)  # the object fits in this sphere
        if kind == "single":
            distance, turn = sc.place_radius * math.sqrt(rng.random()), rng.uniform(0, 2 * math.pi)
            xy = (distance * math.cos(turn), distance * math.sin(turn))
        else:
            half = sc.clutter_area / 2
            xy = (rng.uniform(-half, half), rng.uniform(-half, half))
        z = radius + _uniform(rng, sc.drop_height)  # clutter: above the pile (World.build)
        placed.append(
            PlacedObject(
                object_id=object_id,
                scale=scale,
                mass=_uniform(rng, config.physics.object_mass),
                color=_object_color(rng),
                texture=str(rng.choice(OBJECT_PATTERNS)) if textures else "plain",
                position=(float(xy[0]), float(xy[1]), float(z)),
                orientation=_random_quaternion(rng),
            )
        )
    light_cfg = config.lighting
    elevation = math.radians(_uniform(rng, light_cfg.elevation_deg))
    azimuth = rng.uniform(0, 2 * math.pi)
    light = Light(
        direction=(
            math.cos(elevation) * math.cos(azimuth),
            math.cos(elevation) * math.sin(azimuth),
            math.sin(elevation),
        ),
        ambient=_uniform(rng, light_cfg.ambient),
        diffuse=_uniform(rng, light_cfg.diffuse),
        specular=_uniform(rng, light_cfg.specular),
        shadow=light_cfg.shadow,
    )
    h, s, v = rng.uniform(0.05, 0.15), rng.uniform(0.0, 0.45), rng.uniform(0.35, 0.95)
    return SceneSpec(
        kind=kind,
        objects=tuple(placed),
        camera_distance=_uniform(rng, config.camera.distance),
        camera_tilt_deg=_uniform(rng, config.camera.tilt_deg),
        light=light,
        table_color=(*colorsys.hsv_to_rgb(h, s, v), 1.0),
        table_texture=str(rng.choice(TABLE_PATTERNS)) if textures else "plain",
    )


class World:
    """One pybullet DIRECT connection holding one scene at a time.

    ``objects``: {body id: catalogue id} of the objects on the table now; ``camera``: the scene's
    camera; ``light``: its light.
    """

    def __init__(self, config: SimConfig):
        self.config = config
        self.client = p.connect(p.DIRECT)
        self.objects: dict[int, str] = {}
        self.camera: Camera | None = None
        self.light: Light | None = None
        self.spec: SceneSpec | None = None

    def close(self) -> None:
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- building ---------------------------------------------------------------------------

    def reset(self) -> None:
        """An empty world: gravity, the fixed time step, deterministic pairs, the table."""
        c, phys = self.client, self.config.physics
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -phys.gravity, physicsClientId=c)
        p.setPhysicsEngineParameter(
            fixedTimeStep=phys.time_step,
            numSolverIterations=int(phys.solver_iterations),
            numSubSteps=0,
            deterministicOverlappingPairs=1,
            physicsClientId=c,
        )
        self.textures = TextureBank(c)
        self.objects = {}
        self.table = self._table((0.8, 0.8, 0.8, 1.0), "plain")

    def _table(self, color, texture: str) -> int:
        c, h = self.client, TABLE_HALF
        collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=[h, h, 0.02], physicsClientId=c)
        corners = [[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]]
        repeat = 2 * h / TABLE_TILE
        visual = p.createVisualShape(
            p.GEOM_MESH,
            vertices=corners,
            indices=[0, 1, 2, 0, 2, 3],
            normals=[[0, 0, 1]] * 4,
            uvs=[[0, 0], [repeat, 0], [repeat, repeat], [0, repeat]],
            rgbaColor=list(color),
            visualFramePosition=[0, 0, 0.02],
            physicsClientId=c,
        )
        body = p.createMultiBody(0, collision, visual, [0, 0, -0.02], physicsClientId=c)
        p.changeDynamics(
            body, -1, lateralFriction=self.config.physics.table_lateral_friction,
            physicsClientId=c,
        )  # fmt: skip
        p.changeVisualShape(body, -1, textureUniqueId=self.textures.get(texture), physicsClientId=c)
        return body

    def build(self, spec: SceneSpec) -> None:
        """Reset, lay the table, drop the objects and let them settle; set camera and light."""
        self.reset()
        c, phys = self.client, self.config.physics
        p.changeVisualShape(self.table, -1, rgbaColor=list(spec.table_color), physicsClientId=c)
        p.changeVisualShape(
            self.table, -1, textureUniqueId=self.textures.get(spec.table_texture),
            physicsClientId=c,
        )  # fmt: skip
        friction = (
            phys.object_lateral_friction,
            phys.object_spinning_friction,
            phys.object_rolling_friction,
        )
        for i, obj in enumerate(spec.objects):
            x, y, z = obj.position
            if i:  # clutter: drop each object onto the pile, one after the other
                z += max(p.getAABB(b, physicsClientId=c)[1][2] for b in self.objects)
            body = load_object(
                c,
                asset(obj.object_id),
                obj.scale,
                obj.mass,
                (x, y, z),
                obj.orientation,
                obj.color,
                self.textures.get(obj.texture),
                friction,
            )
            self.objects[body] = obj.object_id
            if i < len(spec.objects) - 1:
                self.settle(phys.settle_time / 2)
        self.settle(phys.settle_time)
        self.camera = Camera.looking_down(
            self.config.camera, spec.camera_distance, spec.camera_tilt_deg
        )
        self.light = spec.light
        self.spec = spec

    def restore(self, spec: SceneSpec, settled: list[tuple[str, np.ndarray, np.ndarray]]) -> None:
        """Rebuild ``spec``'s scene from scratch with its objects at the ``settled`` poses
        ((object id, centre position, quaternion) in spec order): a fresh copy of a settled scene,
        identical whatever happened in the world before (no settling needed)."""
        camera, light = self.camera, self.light
        self.reset()
        c, phys = self.client, self.config.physics
        self._paint_table(spec)
        friction = (
            phys.object_lateral_friction,
            phys.object_spinning_friction,
            phys.object_rolling_friction,
        )
        for obj, (object_id, position, orientation) in zip(spec.objects, settled):
            if obj.object_id != object_id:
                raise ValueError(f"restore: {object_id} does not match the spec's {obj.object_id}")
            body = load_object(
                c, asset(object_id), obj.scale, obj.mass, position, orientation, obj.color,
                self.textures.get(obj.texture), friction,
            )  # fmt: skip
            self.objects[body] = object_id
        self.camera, self.light, self.spec = camera, light, spec

    def _paint_table(self, spec: SceneSpec) -> None:
        c = self.client
        p.changeVisualShape(self.table, -1, rgbaColor=list(spec.table_color), physicsClientId=c)
        p.changeVisualShape(
            self.table, -1, textureUniqueId=self.textures.get(spec.table_texture),
            physicsClientId=c,
        )  # fmt: skip

    def add_box(self, size, position, mass: float = 0.1, yaw: float = 0.0,
                color=(0.8, 0.3, 0.2, 1.0)) -> int:  # fmt: skip
        """A box of ``size`` (3,) m at ``position`` (its centre), with the objects' friction: for
        tests and calibration. Registered as object "box"."""
        c, phys = self.client, self.config.physics
        half = [s / 2 for s in size]
        collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        visual = p.createVisualShape(
            p.GEOM_BOX, halfExtents=half, rgbaColor=list(color), physicsClientId=c
        )
        body = p.createMultiBody(
            mass, collision, visual, list(position), p.getQuaternionFromEuler([0, 0, yaw]),
            physicsClientId=c,
        )  # fmt: skip
        p.changeDynamics(
            body, -1, lateralFriction=phys.object_lateral_friction,
            spinningFriction=phys.object_spinning_friction,
            rollingFriction=phys.object_rolling_friction, physicsClientId=c,
        )  # fmt: skip
        self.objects[body] = "box"
        return body

    # --- time -------------------------------------------------------------------------------

    def step(self, steps: int = 1) -> None:
        for _ in range(int(steps)):
            p.stepSimulation(physicsClientId=self.client)

    def settle(self, max_time: float) -> float:
        """Step until every object is still (or ``max_time`` s passed, at least a quarter of
        it); returns the simulated seconds."""
        dt = self.config.physics.time_step
        chunk = max(1, round(0.1 / dt))
        elapsed, minimum = 0.0, max_time / 4
        while elapsed < max_time:
            self.step(chunk)
            elapsed += chunk * dt
            if elapsed >= minimum and self.still():
                break
        return elapsed

    def still(self) -> bool:
        for body in self.objects:
            linear, angular = p.getBaseVelocity(body, physicsClientId=self.client)
            if np.linalg.norm(linear) > SETTLE_SPEED or np.linalg.norm(angular) > SETTLE_SPIN:
                return False
        return True

    # --- queries ----------------------------------------------------------------------------

    def pose(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), quaternion xyzw (4,)) of a body's base."""
        position, orientation = p.getBasePositionAndOrientation(body, physicsClientId=self.client)
        return np.asarray(position), np.asarray(orientation)

    def lowest_point(self, body: int) -> float:
        """z of the body's lowest point (its bounding box's bottom), m."""
        return float(p.getAABB(body, physicsClientId=self.client)[0][2])

    def remove(self, body: int) -> None:
        p.removeBody(body, physicsClientId=self.client)
        self.objects.pop(body, None)

    def on_table(self, below: float = -0.05) -> list[int]:
        """Objects not fallen off the table (their lowest point above ``below`` m)."""
        return [b for b in self.objects if self.lowest_point(b) > below]
