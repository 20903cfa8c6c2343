"""The ``lowlight`` config node: its defaults, checks and per-image seeds (no torch needed).

``LowLightConfig`` is also the Hydra schema of conf/lowlight/*.yaml (``vergnet.configs``), so this
module imports only the standard library and numpy: composing a config (``--help``, shell
completion) does not pay for torch. The image models (``darken``, ``darken_physical``) and the
reasons for the defaults are in ``vergnet.data.lowlight``.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields

import numpy as np

# Paper model defaults (module docstring gives the reasons).
DEFAULT_GAMMA = 1.5
DEFAULT_NOISE_MEAN = 0.0
DEFAULT_NOISE_STD = 0.03

# Physical model defaults. FULL_WELL is the number of photo-electrons that makes a full-scale (1.0)
# pixel at the camera's gain: a 1.4 um-pixel consumer sensor (e.g. the RealSense D4xx RGB module)
# holds ~4-6 ke- at base gain, and the 4-6x analogue gain a camera applies in dim rooms leaves
# ~1000 e- per full-scale DN. READ_NOISE is input-referred, ~1.5-3 e- on modern CMOS at high gain.
# LIGHT_LEVEL 0.1 = the scene is 10x darker than the one the image was taken in (about 3.3 stops).
DEFAULT_LIGHT_LEVEL = 0.1
DEFAULT_FULL_WELL = 1000.0
DEFAULT_READ_NOISE = 2.0
DEFAULT_BITS = 8

MODES = ("none", "gamma", "physical")


def sample_seed(base_seed: int, sample_id: str) -> int:
    """A stable seed in [0, 2^63) for one image: the same in every run, process and Python version.

    Python's ``hash(str)`` is salted per process (PYTHONHASHSEED), so it cannot be used here.
    """
    digest = hashlib.sha256(f"{int(base_seed)}:{sample_id}".encode()).digest()
    return int.from_bytes(digest[:8], "big") & (2**63 - 1)


def _check(name: str, ok: bool, problem: str, value) -> None:
    if not ok:
        raise ValueError(f"{name} {problem}, got {value!r}")


def _is_number(value) -> bool:
    return (
        isinstance(value, (int, float, np.integer, np.floating))
        and not isinstance(value, bool)
        and math.isfinite(value)
    )


# -----------------------------------------------------------------------------
# Configuration: the `lowlight` node


@dataclass(frozen=True)
class LowLightConfig:
    """The ``lowlight`` config node. ``mode``: "none" (identity), "gamma" (paper), "physical".

    gamma / noise_mean / noise_std feed ``darken``; light_level / full_well / read_noise / bits
    feed ``darken_physical``; ``seed`` is the base seed that ``seed_for`` mixes with image ids.
    """

    mode: str = "none"
    gamma: float = DEFAULT_GAMMA
    noise_mean: float = DEFAULT_NOISE_MEAN
    noise_std: float = DEFAULT_NOISE_STD
    light_level: float = DEFAULT_LIGHT_LEVEL
    full_well: float = DEFAULT_FULL_WELL
    read_noise: float = DEFAULT_READ_NOISE
    bits: int = DEFAULT_BITS
    seed: int = 0

    @classmethod
    def from_mapping(cls, node: Mapping | LowLightConfig | None) -> LowLightConfig:
        """Build and validate from a dict / DictConfig; missing keys take the defaults."""
        if isinstance(node, LowLightConfig):
            return node.validate()
        node = {} if node is None else dict(node)
        known = {f.name for f in fields(cls)}
        for key in node:
            if key not in known:
                raise ValueError(f"lowlight.{key}: unknown key (known: {', '.join(sorted(known))})")
        return cls(**node).validate()

    def validate(self) -> LowLightConfig:
        """Raise ValueError naming the ``lowlight.<key>`` that is wrong; return self."""

        def check(key: str, ok: bool, problem: str) -> None:
            _check(f"lowlight.{key}", ok, problem, getattr(self, key))

        check("mode", self.mode in MODES, f"must be one of {MODES}")
        check("gamma", _is_number(self.gamma) and self.gamma > 0, "must be a finite number > 0")
        check("noise_mean", _is_number(self.noise_mean), "must be a finite number")
        check("noise_std", _is_number(self.noise_std) and self.noise_std >= 0, "must be >= 0")
        check(
            "light_level",
            _is_number(self.light_level) and 0 < self.light_level <= 1,
            "must be in (0, 1]",
        )
        check(
            "full_well", _is_number(self.full_well) and self.full_well > 0, "must be > 0 electrons"
        )
        check(
            "read_noise",
            _is_number(self.read_noise) and self.read_noise >= 0,
            "must be >= 0 electrons",
        )
        is_int = lambda v: isinstance(v, (int, np.integer)) and not isinstance(v, bool)  # noqa: E731
        check("bits", is_int(self.bits) and 1 <= self.bits <= 16, "must be an int in [1, 16]")
        check("seed", is_int(self.seed), "must be an int")
        return self

    def to_dict(self) -> dict:
        return asdict(self)

    def seed_for(self, sample_id: str) -> int:
        """The per-image seed: ``sample_seed(self.seed, sample_id)``."""
        return sample_seed(self.seed, sample_id)
