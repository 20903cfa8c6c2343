"""Low light in simulation, two ways (``sim.lighting.how``), both from the ``lowlight`` node.

- ``image_model``: the scene is rendered under its normal light and the ``lowlight`` node is
  applied to the image (``vergnet.data.lowlight.apply_lowlight``): the paper's model ``I^g + N(mu, sigma)``
  (mode gamma), the physical sensor model (mode physical) or nothing (mode none).
- ``dim_scene``: the renderer's ambient, diffuse and specular coefficients are multiplied by
  ``lowlight.light_level`` (the scene itself is dim: shading, shadows and highlights darken
  together, which no curve on the image reproduces exactly), then the sensor adds its noise:
  ``darken_physical`` at light level 1 (shot noise on the dim signal, read noise, quantisation
  to ``lowlight.bits``), with ``full_well`` / ``read_noise`` / ``bits`` from the node. Needs
  ``lowlight.mode=physical``.

Frames come out as uint8, as a camera delivers them (and as the paper's 8-bit images). The noise
seed of a frame is ``lowlight.seed_for(frame key)``: the same seed and key give the same frame.
"""

from __future__ import annotations

import numpy as np

from vergnet.data.lowlight import LowLightConfig, apply_lowlight, darken_physical
from vergnet.sim.camera import Frame
from vergnet.sim.config import LIGHTING_HOW
from vergnet.sim.scene import World


def check_condition(lowlight: LowLightConfig, how: str) -> None:
    """Raise ValueError for a combination that cannot be simulated as asked."""
    if how not in LIGHTING_HOW:
        raise ValueError(f"sim.lighting.how must be one of {LIGHTING_HOW}, got {how!r}")
    if how == "dim_scene" and lowlight.mode != "physical":
        raise ValueError(
            f"sim.lighting.how=dim_scene dims the renderer's light by lowlight.light_level and "
            f"adds the physical sensor noise: it needs lowlight.mode=physical, got "
            f"lowlight.mode={lowlight.mode!r} (use sim.lighting.how=image_model for the paper's "
            "gamma model)"
        )


def condition(lowlight: LowLightConfig, how: str) -> dict:
    """The condition as recorded in results: the lowlight node plus ``how``."""
    return {**lowlight.to_dict(), "how": how}


def to_uint8(rgb: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(np.asarray(rgb, dtype=np.float32) * 255.0), 0, 255).astype(np.uint8)


def observe(world: World, lowlight: LowLightConfig, how: str, frame_key: str) -> tuple[
    np.ndarray, Frame
]:  # fmt: skip
    """Render the world's scene under the condition -> (camera RGB (H, W, 3) uint8, the render).

    The render's ``rgb`` is the clean image (normal light for image_model, the dim render for
    dim_scene); the returned RGB is what the robot's camera delivers.
    """
    check_condition(lowlight, how)
    seed = lowlight.seed_for(frame_key)
    if how == "dim_scene":
        frame = world.camera.render(world.client, world.light.dimmed(lowlight.light_level))
        noisy = darken_physical(
            frame.rgb.astype(np.float32) / 255.0,
            light_level=1.0,
            full_well=lowlight.full_well,
            read_noise=lowlight.read_noise,
            bits=int(lowlight.bits),
            seed=seed,
        )
        return to_uint8(noisy), frame
    frame = world.camera.render(world.client, world.light)
    if lowlight.mode == "none":
        return frame.rgb.copy(), frame
    return to_uint8(
        apply_lowlight(lowlight, frame.rgb.astype(np.float32) / 255.0, seed=seed)
    ), frame
