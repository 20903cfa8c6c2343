"""Procedural grey-level textures for objects and the table, tinted by the body colour.

pybullet multiplies a texture by the visual shape's RGBA colour, so a handful of grey patterns
and a colour per scene give the variety: plain, stripes, checks, dots and value noise for objects;
plain, fine noise, wood-like grain and a cloth weave for the table. The patterns are fixed (their
own seeds), written once per process to a temporary folder, and loaded into a pybullet world
when a scene first asks for them (``resetSimulation`` forgets textures).
"""

from __future__ import annotations

import functools
import os
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pybullet as p

SIZE = 128
OBJECT_PATTERNS = ("plain", "stripes", "fine_stripes", "checks", "dots", "noise")
TABLE_PATTERNS = ("plain", "noise", "grain", "weave")
VERSION = 1  # part of the folder name: bump when a pattern changes


def _noise(rng: np.random.Generator, cells: int) -> np.ndarray:
    """Smooth value noise in [0, 1], (SIZE, SIZE), periodic (the texture repeats seamlessly)."""
    grid = rng.random((cells, cells)).astype(np.float32)
    tiled = np.tile(grid, (3, 3))
    big = cv2.resize(tiled, (3 * SIZE, 3 * SIZE), interpolation=cv2.INTER_CUBIC)
    return np.clip(big[SIZE : 2 * SIZE, SIZE : 2 * SIZE], 0, 1)


def pattern(name: str) -> np.ndarray:
    """The grey texture ``name`` -> (SIZE, SIZE) uint8 (values 70-255: tints stay visible)."""
    yy, xx = np.mgrid[0:SIZE, 0:SIZE].astype(np.float32)
    rng = np.random.default_rng(sum(map(ord, name)))  # a fixed seed per pattern
    if name == "plain":
        grey = np.ones((SIZE, SIZE), np.float32)
    elif name == "stripes":
        grey = 0.55 + 0.45 * (np.sin(2 * np.pi * (xx + yy) / 32) > 0)
    elif name == "fine_stripes":
        grey = 0.6 + 0.4 * (np.sin(2 * np.pi * xx / 16) > 0)
    elif name == "checks":
        grey = 0.5 + 0.5 * (((xx // 32) + (yy // 32)) % 2)
    elif name == "dots":
        cx, cy = (xx % 32) - 16, (yy % 32) - 16
        grey = np.where(cx**2 + cy**2 < 64, 0.45, 1.0)
    elif name == "noise":
        grey = 0.5 + 0.5 * _noise(rng, 8)
    elif name == "grain":
        wobble = 4 * _noise(rng, 4)  # periodic, and 8 whole stripes: the texture tiles seamlessly
        grey = 0.8 + 0.2 * np.sin(2 * np.pi * (yy + wobble * 4) / 16) * (0.5 + _noise(rng, 16))
    elif name == "weave":
        grey = 0.8 + 0.1 * np.sign(np.sin(np.pi * xx / 4)) * np.sign(np.sin(np.pi * yy / 4))
    else:
        raise ValueError(f"unknown texture pattern {name!r}")
    return np.clip(np.rint(70 + 185 * np.clip(grey, 0, 1)), 0, 255).astype(np.uint8)


@functools.lru_cache(maxsize=1)
def texture_folder() -> Path:
    """The per-process folder holding every pattern as a PNG (written once)."""
    folder = Path(tempfile.gettempdir()) / f"vergnet-sim-textures-v{VERSION}-{os.getpid()}"
    folder.mkdir(parents=True, exist_ok=True)
    for name in sorted(set(OBJECT_PATTERNS) | set(TABLE_PATTERNS)):
        path = folder / f"{name}.png"
        if not path.is_file():
            grey = pattern(name)
            cv2.imwrite(str(path), cv2.merge([grey, grey, grey]))
    return folder


class TextureBank:
    """Texture ids of one pybullet world, loaded on first use (forget it after a reset)."""

    def __init__(self, client: int):
        self.client = client
        self.ids: dict[str, int] = {}

    def get(self, name: str) -> int:
        if name not in self.ids:
            path = texture_folder() / f"{name}.png"
            self.ids[name] = p.loadTexture(str(path), physicsClientId=self.client)
        return self.ids[name]
