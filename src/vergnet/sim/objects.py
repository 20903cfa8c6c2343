"""The objects: a catalogue of pybullet_data meshes with a fixed object-wise split, and loading.

Catalogue (``catalogue()``, built once per process from the mesh files):

- ``r000`` ... ``r999``: pybullet_data's procedurally generated ``random_urdfs`` (compounds of
  convex parts). Left out, and listed in ``excluded()``: meshes with non-finite vertices
  (``r168``) and meshes flatter than ``world.min_aspect`` (smallest / largest extent).
- everyday objects shipped with pybullet_data: ``mug``, ``jenga`` (train) and ``duck``,
  ``teddy`` (test).

The split is fixed and recorded with every result: ``r900`` - ``r999`` (and duck, teddy) are test
objects, everything else trains (``TEST_RANDOM``); the test list starts with the everyday objects.
Their URDF files are not used: the URDFs give every object an inertia of 1 kg m^2 and put the
centre of mass at the mesh origin (outside the teddy). Instead each object is built from its mesh
with ``createMultiBody``: collision = the mesh's convex parts, centre of mass at the centre of the
mesh's bounding box, inertia computed by Bullet, mass, scale and friction from the scene spec.
Random objects get a visual mesh of their own (``textured_mesh_file``), with box-projected
texture coordinates (the files have none), so that they can carry a texture; everyday objects
keep their own visual mesh.
"""

from __future__ import annotations

import functools
import hashlib
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p
import pybullet_data

from vergnet.io import atomic_write_text

DATA = Path(pybullet_data.getDataPath())
RANDOM_COUNT = 1000
TEST_RANDOM = range(900, 1000)  # random_urdfs in the test split; the rest train
RANDOM_SCALE = 0.015  # the random_urdfs files' own mesh scale
TEXTURE_TILE = 0.03  # m per texture repeat on random objects at their files' scale
MESH_VERSION = 1  # of the textured copies (part of their file names)


@dataclass(frozen=True)
class ObjectAsset:
    """One catalogue entry. ``extents``: axis-aligned size of the collision mesh at
    ``mesh_scale`` (m, mesh axes); ``center``: that box's centre (the centre of mass)."""

    id: str
    split: str  # "train" | "test"
    collision: str  # path under pybullet_data
    visual: str
    mesh_scale: tuple[float, float, float]
    extents: tuple[float, float, float]
    center: tuple[float, float, float]
    own_visual: bool  # True: build a textured visual mesh from the file (random objects)

    @property
    def aspect(self) -> float:
        return min(self.extents) / max(self.extents)


EVERYDAY = {  # id: (split, collision file, visual file, mesh scale)
    "mug": ("train", "objects/mug_col.obj", "objects/mug.obj", (1.0, 1.0, 1.0)),
    "jenga": ("train", "jenga/jenga.obj", "jenga/jenga.obj", (0.15, 0.05, 0.03)),
    "duck": ("test", "duck_vhacd.obj", "duck.obj", (0.05, 0.05, 0.05)),
    "teddy": ("test", "teddy2_VHACD_CHs.obj", "teddy2_VHACD_CHs.obj", (0.1, 0.1, 0.1)),
}
OWN_TEXTURE = ("duck", "jenga")  # everyday objects whose files carry a texture: not tinted


@functools.cache
def read_obj(path: str) -> tuple[np.ndarray, list[list[int]]]:
    """Vertices (N, 3) float64 and faces (lists of 0-based vertex indices) of a Wavefront file."""
    vertices, faces = [], []
    with open(path, encoding="utf-8", errors="replace") as handle:
        for line in handle:
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                vertices.append([float(v) for v in parts[1:4]])
            elif parts[0] == "f":
                faces.append([int(item.split("/")[0]) - 1 for item in parts[1:]])
    return np.asarray(vertices, dtype=np.float64).reshape(-1, 3), faces


def _asset(id_: str, split: str, collision: str, visual: str, scale, own: bool) -> ObjectAsset:
    vertices = read_obj(str(DATA / collision))[0] * np.asarray(scale)
    if len(vertices) == 0 or not np.isfinite(vertices).all():
        extents = center = (math.nan,) * 3
    else:
        low, high = vertices.min(axis=0), vertices.max(axis=0)
        extents, center = tuple((high - low).tolist()), tuple(((high + low) / 2).tolist())
    return ObjectAsset(id_, split, collision, visual, tuple(scale), extents, center, own)


@functools.cache
def _all_assets() -> tuple[ObjectAsset, ...]:
    assets = []
    for name, (split, collision, visual, scale) in EVERYDAY.items():
        assets.append(_asset(name, split, collision, visual, scale, own=False))
    for index in range(RANDOM_COUNT):
        path = f"random_urdfs/{index:03d}/{index:03d}.obj"
        split = "test" if index in TEST_RANDOM else "train"
        assets.append(_asset(f"r{index:03d}", split, path, path, (RANDOM_SCALE,) * 3, own=True))
    return tuple(assets)


def _usable(asset: ObjectAsset, min_aspect: float) -> str | None:
    """Why ``asset`` is left out, or None."""
    if not all(math.isfinite(e) and e > 0 for e in asset.extents):
        return "non-finite or empty mesh"
    if asset.aspect < min_aspect:
        return f"flat: smallest / largest extent {asset.aspect:.3f} < min_aspect {min_aspect}"
    return None


def catalogue(min_aspect: float = 0.15, everyday: bool = True) -> dict[str, list[ObjectAsset]]:
    """{"train": [...], "test": [...]}: the usable objects of each split, in catalogue order
    (everyday objects first, then r000 ...)."""
    out: dict[str, list[ObjectAsset]] = {"train": [], "test": []}
    for asset in _all_assets():
        if (everyday or asset.own_visual) and _usable(asset, min_aspect) is None:
            out[asset.split].append(asset)
    return out


def excluded(min_aspect: float = 0.15) -> dict[str, str]:
    """{object id: reason} for every catalogue object left out."""
    return {a.id: reason for a in _all_assets() if (reason := _usable(a, min_aspect)) is not None}


def asset(object_id: str) -> ObjectAsset:
    """The catalogue entry ``object_id`` (KeyError naming the id when there is none)."""
    for entry in _all_assets():
        if entry.id == object_id:
            return entry
    raise KeyError(f"unknown object id {object_id!r} (r000-r999, {', '.join(EVERYDAY)})")


# --------------------------------------------------------------------------------------------
# Loading into a pybullet world
# --------------------------------------------------------------------------------------------


def textured_mesh_file(path: str) -> Path:
    """A copy of the mesh as a flat-shaded triangle soup with box-projected texture coordinates
    (``vt``: each face projected on the axis plane it faces most, one repeat per
    ``TEXTURE_TILE`` m at the random objects' own scale) and face normals; written once to the
    temporary folder. pybullet loads and caches a visual mesh from a file; building it from
    vertex lists instead leaks about 0.7 MB per call (measured), which a labelling run of
    thousands of scene copies cannot afford."""
    digest = hashlib.sha1(f"{MESH_VERSION}:{path}".encode()).hexdigest()[:12]
    out = Path(tempfile.gettempdir()) / "vergnet-sim-meshes" / f"{Path(path).stem}-{digest}.obj"
    if out.is_file():
        return out
    vertices, faces = read_obj(path)
    tris = []
    for face in faces:
        for k in range(1, len(face) - 1):  # fan-triangulate polygons
            tris.append((face[0], face[k], face[k + 1]))
    tri = vertices[np.asarray(tris, dtype=np.int64).reshape(-1, 3)]  # (T, 3, 3)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True) + 1e-12
    planes = np.array([[1, 2], [0, 2], [0, 1]])[np.abs(normal).argmax(axis=1)]
    uv = np.take_along_axis(tri, np.repeat(planes[:, None, :], 3, axis=1), axis=2)
    uv = uv * (RANDOM_SCALE / TEXTURE_TILE)
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in tri.reshape(-1, 3)]
    lines += [f"vt {a:.5f} {b:.5f}" for a, b in uv.reshape(-1, 2)]
    lines += [f"vn {x:.5f} {y:.5f} {z:.5f}" for x, y, z in normal]
    for t in range(len(tri)):
        a, b, c = 3 * t + 1, 3 * t + 2, 3 * t + 3
        lines.append(f"f {a}/{a}/{t + 1} {b}/{b}/{t + 1} {c}/{c}/{t + 1}")
    atomic_write_text(out, "\n".join(lines) + "\n")
    return out


def load_object(
    client: int,
    entry: ObjectAsset,
    scale: float,
    mass: float,
    position,
    orientation,
    color,
    texture: int | None,
    friction: tuple[float, float, float],
) -> int:
    """Create ``entry`` at ``scale`` times its mesh scale -> pybullet body id.

    position (3,) m and orientation (quaternion xyzw) place the centre of the mesh's bounding
    box (the centre of mass); color RGBA in [0, 1]
    tints the object (not the everyday objects with a texture of their own, ``OWN_TEXTURE``);
    texture: a pybullet texture id for random objects, or None; friction: (lateral, spinning,
    rolling).
    """
    mesh_scale = [float(s) * scale for s in entry.mesh_scale]
    center = np.asarray(entry.center, dtype=np.float64) * scale
    rotation = np.asarray(p.getMatrixFromQuaternion(list(orientation))).reshape(3, 3)
    origin = np.asarray(position, dtype=np.float64) - rotation @ center
    collision = p.createCollisionShape(
        p.GEOM_MESH, fileName=str(DATA / entry.collision), meshScale=mesh_scale,
        physicsClientId=client,
    )  # fmt: skip
    if entry.own_visual:
        visual = p.createVisualShape(
            p.GEOM_MESH, fileName=str(textured_mesh_file(str(DATA / entry.visual))),
            meshScale=mesh_scale, rgbaColor=list(color), physicsClientId=client,
        )  # fmt: skip
    else:
        tint = [1.0, 1.0, 1.0, 1.0] if entry.id in OWN_TEXTURE else list(color)
        visual = p.createVisualShape(
            p.GEOM_MESH, fileName=str(DATA / entry.visual), meshScale=mesh_scale,
            rgbaColor=tint, physicsClientId=client,
        )  # fmt: skip
    body = p.createMultiBody(
        baseMass=float(mass),
        baseCollisionShapeIndex=collision,
        baseVisualShapeIndex=visual,
        basePosition=origin.tolist(),
        baseOrientation=list(orientation),
        baseInertialFramePosition=center.tolist(),
        physicsClientId=client,
    )
    lateral, spinning, rolling = friction
    p.changeDynamics(
        body, -1, lateralFriction=lateral, spinningFriction=spinning, rollingFriction=rolling,
        physicsClientId=client,
    )  # fmt: skip
    if texture is not None and entry.own_visual:
        p.changeVisualShape(body, -1, textureUniqueId=texture, physicsClientId=client)
    return body
