"""Low-light synthesis: the paper's gamma + Gaussian model, a physical sensor model, and dataset copies.

The paper (Sec. IV-A) builds its low-light Cornell and Jacquard sets in two steps on RGB scaled to
[0, 1]: a gamma curve ``I_low = I^g`` (Eq. 17; g in {1.2, 1.5, 1.8}, g > 1 darkens) and additive
Gaussian noise ``N(mu, sigma)`` (Eq. 18). It publishes neither mu nor sigma, and its dataset
repository is empty, so both are configuration here with documented defaults:

- ``noise_mean = 0``: Eq. 18 is a noise model, and a non-zero mean would be a second brightness
  change on top of the gamma curve that the paper never describes.
- ``noise_std = 0.03`` in [0, 1] units (about 7.7 grey levels of 255). The widely copied recipe for
  "add Gaussian noise" in this literature (``np.random.normal(mean=0, var=0.001)`` on the image
  divided by 255) gives sigma = sqrt(0.001) = 0.032, which is most likely what an unspecified
  "Gaussian noise" step meant; LOL-style synthetic sets use sigma of a few to ~10 grey levels. At
  g = 1.8 a mid-grey pixel (0.5 -> 0.29) still has an SNR of ~10, so objects stay visible, as
  they do in the paper's Fig. 6-8; shadows below ~0.15 (-> 0.03) drown in noise, which is the
  point of the exercise. Clipping to [0, 1] after the noise lifts black pixels by about
  sigma / sqrt(2 pi) = 0.012 on average: the same happens to the paper's 8-bit images.

Noise is independent per pixel and per channel and drawn in channel-first order on the CPU, so a
seed gives the same image for numpy (H, W, 3) and torch (3, H, W) inputs and on any device.
``sample_seed`` derives a per-image seed from a base seed and the image id (with hashlib, not
Python's salted ``hash``), so an online-darkened test set is identical across runs, processes and
models. ``darken_to_levels`` darkens a whole frame and rounds it to the file's bit depth: the one
function behind both the offline copies (``lowlight_copy.make_lowlight_copy``) and the online
validation / test images, which are therefore bit-identical to reading the copy.

``darken_physical`` is the more realistic alternative: photo-electrons are Poisson distributed
(shot noise, whose variance grows with the signal, unlike the paper's signal-independent
Gaussian), the readout adds Gaussian read noise, and the ADC quantises to ``bits``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from vergnet.data.lowlight_config import (  # noqa: F401  (re-exported: one import for users)
    DEFAULT_BITS,
    DEFAULT_FULL_WELL,
    DEFAULT_GAMMA,
    DEFAULT_LIGHT_LEVEL,
    DEFAULT_NOISE_MEAN,
    DEFAULT_NOISE_STD,
    DEFAULT_READ_NOISE,
    MODES,
    LowLightConfig,
    _check,
    _is_number,
    sample_seed,
)

# -----------------------------------------------------------------------------
# Seeded generators


def _generator(seed: int | None, generator: torch.Generator | None) -> torch.Generator | None:
    """The generator to draw from: a fresh CPU one for ``seed``; None means torch's global RNG."""
    if seed is not None and generator is not None:
        raise ValueError("pass either seed or generator, not both")
    if seed is None:
        return generator
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an int or None, got {seed!r}")
    return torch.Generator(device="cpu").manual_seed(int(seed))


def _draw_device(generator: torch.Generator | None) -> torch.device:
    # Drawing on the generator's device (CPU for seeds) keeps seeded noise device-independent.
    return generator.device if generator is not None else torch.device("cpu")


# -----------------------------------------------------------------------------
# Layout: every model works on a channel-first float tensor


def _as_chw(rgb) -> tuple[torch.Tensor, Callable[[torch.Tensor], object]]:
    """(Tensor[..., 3, H, W] float32/64, a function that turns a result back into rgb's type)."""
    if isinstance(rgb, torch.Tensor):
        if rgb.ndim < 3 or rgb.shape[-3] != 3:
            raise ValueError(f"rgb tensor must be [..., 3, H, W], got shape {tuple(rgb.shape)}")
        if not rgb.is_floating_point():
            raise ValueError(f"rgb must be float in [0, 1], got dtype {rgb.dtype}")
        work = rgb if rgb.dtype in (torch.float32, torch.float64) else rgb.float()
        return work, lambda t: t.to(rgb.dtype)
    if isinstance(rgb, np.ndarray):
        if rgb.ndim < 3 or rgb.shape[-1] != 3:
            raise ValueError(f"rgb array must be (..., H, W, 3), got shape {rgb.shape}")
        if not np.issubdtype(rgb.dtype, np.floating):
            raise ValueError(f"rgb must be float in [0, 1], got dtype {rgb.dtype}")
        work_dtype = np.float64 if rgb.dtype == np.float64 else np.float32
        work = torch.from_numpy(np.ascontiguousarray(rgb, dtype=work_dtype)).movedim(-1, -3)
        return work, lambda t: np.ascontiguousarray(t.movedim(-3, -1).numpy(), dtype=rgb.dtype)
    raise TypeError(f"rgb must be a torch.Tensor or numpy.ndarray, got {type(rgb).__name__}")


# -----------------------------------------------------------------------------
# The paper's model: gamma curve (Eq. 17) + additive Gaussian noise (Eq. 18)


def darken(
    rgb,
    gamma: float = DEFAULT_GAMMA,
    noise_mean: float = DEFAULT_NOISE_MEAN,
    noise_std: float = DEFAULT_NOISE_STD,
    generator: torch.Generator | None = None,
    seed: int | None = None,
):
    """``clip(I^gamma + N(noise_mean, noise_std), 0, 1)`` on RGB in [0, 1] (paper Eq. 17-18).

    rgb: Tensor[..., 3, H, W] or ndarray (..., H, W, 3), float in [0, 1] (clamped into it first,
    since a negative base has no real power). Returns the same type, shape and dtype (on the
    input's device). gamma > 1 darkens, < 1 brightens. noise_mean / noise_std are in [0, 1] units
    (fractions of full scale): the default sigma 0.03 is ~7.7 grey levels of 255, chosen as
    explained in the module docstring. The noise is i.i.d. per pixel and channel. Deterministic for
    a given ``seed`` (int) or ``generator``; with neither, torch's global RNG is used.
    """
    _check("gamma", _is_number(gamma) and gamma > 0, "must be a finite number > 0", gamma)
    _check("noise_mean", _is_number(noise_mean), "must be a finite number", noise_mean)
    _check("noise_std", _is_number(noise_std) and noise_std >= 0, "must be >= 0", noise_std)
    x, restore = _as_chw(rgb)
    gen = _generator(seed, generator)
    out = x.clamp(0.0, 1.0).pow(gamma)
    if noise_std > 0:
        # float32 draws whatever the input dtype, so float32 and float64 inputs get the same noise.
        noise = torch.randn(x.shape, generator=gen, device=_draw_device(gen))
        out = out + (noise_mean + noise_std * noise).to(device=x.device, dtype=x.dtype)
    elif noise_mean != 0:
        out = out + noise_mean
    return restore(out.clamp(0.0, 1.0))


# -----------------------------------------------------------------------------
# A physical model: fewer photons, shot noise, read noise, ADC quantisation


def darken_physical(
    rgb,
    light_level: float = DEFAULT_LIGHT_LEVEL,
    full_well: float = DEFAULT_FULL_WELL,
    read_noise: float = DEFAULT_READ_NOISE,
    bits: int = DEFAULT_BITS,
    generator: torch.Generator | None = None,
    seed: int | None = None,
):
    """Re-expose rgb at ``light_level`` of its light with a simple CMOS model (more realistic).

    rgb: Tensor[..., 3, H, W] or ndarray (..., H, W, 3), float in [0, 1]; returns the same type,
    shape and dtype. The model, per pixel and channel:

        electrons ~ Poisson(rgb * light_level * full_well)      shot noise (variance = mean)
                  + Normal(0, read_noise)                        readout
        out       = clip(round(electrons / full_well * (2^bits - 1)), 0, 2^bits - 1) / (2^bits - 1)

    so E[out] ~= light_level * rgb and Var[out] = (light_level * rgb * full_well + read_noise^2)
    / full_well^2 + (quantisation step)^2 / 12: the noise grows with the signal, as on a real
    sensor, and dark images lose grey levels to the ADC. rgb is treated as a linear radiance
    fraction (an sRGB PNG is gamma-encoded, so ``light_level`` acts on encoded values; the
    simplification keeps E[out] = light_level * rgb easy to reason about). full_well: electrons of
    a full-scale pixel at the camera's gain (default 1000 e-, see DEFAULT_FULL_WELL); read_noise:
    e- RMS (default 2); bits: ADC depth (1-16). No black-level offset: negative readings clip to 0.
    """
    _check(
        "light_level",
        _is_number(light_level) and 0 < light_level <= 1,
        "must be in (0, 1]",
        light_level,
    )
    _check("full_well", _is_number(full_well) and full_well > 0, "must be > 0 electrons", full_well)
    _check(
        "read_noise",
        _is_number(read_noise) and read_noise >= 0,
        "must be >= 0 electrons",
        read_noise,
    )
    ok_bits = isinstance(bits, (int, np.integer)) and not isinstance(bits, bool) and 1 <= bits <= 16
    _check("bits", ok_bits, "must be an int in [1, 16]", bits)
    x, restore = _as_chw(rgb)
    gen = _generator(seed, generator)
    dev = _draw_device(gen)
    expected = x.clamp(0.0, 1.0).to(dev) * (light_level * full_well)
    electrons = torch.poisson(expected, generator=gen)
    if read_noise > 0:
        noise = torch.randn(x.shape, generator=gen, device=dev)
        electrons = electrons + read_noise * noise.to(electrons.dtype)
    levels = 2 ** int(bits) - 1
    counts = torch.round(electrons * (levels / full_well)).clamp(0, levels) + 0.0  # no -0.0
    return restore((counts / levels).to(x.device))


def apply_lowlight(cfg: LowLightConfig, rgb, seed: int | None = None, generator=None):
    """Darken rgb as ``cfg`` says (see ``darken`` / ``darken_physical`` for shapes); mode "none"
    returns rgb itself. For a reproducible test set pass ``seed=cfg.seed_for(sample.id)``;
    ``generator``: a ``torch.Generator``."""
    if cfg.mode == "none":
        return rgb
    if cfg.mode == "gamma":
        return darken(rgb, cfg.gamma, cfg.noise_mean, cfg.noise_std, generator, seed)
    if cfg.mode == "physical":
        return darken_physical(
            rgb, cfg.light_level, cfg.full_well, cfg.read_noise, cfg.bits, generator, seed
        )
    raise ValueError(f"lowlight.mode must be one of {MODES}, got {cfg.mode!r}")


# -----------------------------------------------------------------------------
# A darkened frame as an image file stores it


def darken_to_levels(rgb: np.ndarray, cfg: LowLightConfig, seed: int, levels: int = 255):
    """Darken an (H, W, 3) float32 RGB frame with ``cfg`` and ``seed``, round to ``levels``.

    Returns the integer codes (uint8 for ``levels`` <= 255, else uint16) that an image file of that
    depth stores: ``round(apply_lowlight(cfg, rgb, seed) * levels)``. The noise is drawn for exactly the
    pixels given, so the same frame, config and seed give the same codes wherever this runs.
    ``codes / levels`` (float32) is what reading such a file gives back.
    """
    dark = apply_lowlight(cfg, rgb, seed=seed)
    dtype = np.uint8 if levels <= 255 else np.uint16
    return np.round(dark * levels).astype(dtype)


def from_levels(codes: np.ndarray, levels: int) -> np.ndarray:
    """Integer codes -> float32 in [0, 1], exactly as ``depth.read_rgb`` scales a file's pixels."""
    return codes.astype(np.float32) / float(levels)
