"""Synthetic objects: parts (rounded rectangles, ellipses, rings) in an object frame, by family.

An object is a few ``Part``s in its own frame (u, v) in pixels, each with a colour, a texture and a
height profile. ``FAMILIES`` is the table of object families: for each, its weight within its group
(thick or thin), a builder and the builder's parameters (lengths in px at Cornell's scale, heights
in mm). ``sample_object`` draws a family by weight, builds its parts and paints them.

Every random number comes from the ``rng`` passed in, in a fixed order: a builder's draws are part
of the generator's output (changing their order changes every dataset; bump GENERATOR_VERSION).
"""

from __future__ import annotations

import colorsys
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from vergnet.data.synthetic.camera import PX_TO_M

MM = 0.001  # m


@dataclass
class Part:
    """One primitive of an object. Lengths in pixels (object frame), heights in metres.

    ``size``: rect half-sizes (a, b) along its own (u, v); ellipse semi-axes (a, b); ring radii
    (r_in, r_out). ``profile``: "flat" (bevelled top of ``bevel`` px) or "round" (circular cross-
    section over the part's inradius: cylinder, dome, torus). ``slope`` tilts the top along u.
    """

    kind: str  # "rect" | "ellipse" | "ring"
    center: tuple[float, float]
    size: tuple[float, float]
    rotation: float = 0.0
    corner: float = 0.0
    height: float = 0.02
    profile: str = "flat"
    bevel: float = 2.0
    slope: float = 0.0
    color: tuple[float, float, float] = (0.5, 0.5, 0.5)
    color2: tuple[float, float, float] = (0.2, 0.2, 0.2)
    texture: str = "solid"  # solid | stripes | checks | noise | label
    period: float = 8.0
    texture_angle: float = 0.0
    gloss: float = 0.0

    def extent(self) -> float:
        """Distance from the object origin that bounds the part, px."""
        reach = math.hypot(*self.size) if self.kind == "rect" else max(self.size)
        return math.hypot(*self.center) + reach


@dataclass
class ObjectSpec:
    """One synthetic object: its parts and what it is (``thin``: millimetres high)."""

    object_id: int
    family: str
    thin: bool
    parts: list[Part]
    noise_seed: int
    radius: float = field(init=False)

    def __post_init__(self):
        self.radius = max(p.extent() for p in self.parts)


# --------------------------------------------------------------------------------------------
# Drawing lengths and heights
# --------------------------------------------------------------------------------------------


class Draw:
    """The random draws of a builder at image scale ``s``: px lengths scale, mm heights do not."""

    def __init__(self, rng: np.random.Generator, s: float):
        self.rng, self.s = rng, s

    def u(self, low: float, high: float) -> float:
        return self.rng.uniform(low, high)

    def px(self, spec) -> float:
        """A length: a (low, high) range is drawn, a number is fixed; both at Cornell's scale."""
        if isinstance(spec, tuple):
            return self.rng.uniform(*spec) * self.s
        return spec * self.s

    def mm(self, low: float, high: float) -> float:
        """A height in metres drawn from a range in millimetres."""
        return self.rng.uniform(low, high) * MM

    def pick(self, options) -> str:
        return str(self.rng.choice(list(options)))

    def chance(self, p: float) -> bool:
        return self.rng.random() < p


def _rect(
    length, width, height, profile="flat", center=(0.0, 0.0), rotation=0.0, corner=None, **kw
):
    corner = min(length, width) / 2 * 0.5 if corner is None else corner
    size = (length / 2, width / 2)
    return Part("rect", center, size, rotation, corner, height, profile, **kw)


# --------------------------------------------------------------------------------------------
# Builders: (draws, parameters) -> parts. Draw order is part of the output.
# --------------------------------------------------------------------------------------------


def build_bar(d: Draw, p: dict) -> list[Part]:
    """A round (cylinder) or flat bar."""
    width = d.px(p["width"])
    if d.chance(p["round_chance"]):
        return [
            _rect(d.px(p["round_length"]), width, width * PX_TO_M / d.s, "round", corner=width / 2)
        ]
    length = d.px(p["flat_length"])
    height = d.mm(*p["flat_height_mm"])
    return [_rect(length, width, height, "flat", bevel=d.px(p["bevel"]), slope=d.u(*p["slope"]))]


def build_slab(d: Draw, p: dict) -> list[Part]:
    """A flat rounded rectangle: boxes, cards, sheets. ``bevel_px`` is an unscaled bevel."""
    length, width = d.px(p["length"]), d.px(p["width"])
    height, corner = d.mm(*p["height_mm"]), d.px(p["corner"])
    bevel = d.px(p["bevel"]) if "bevel" in p else p["bevel_px"]
    return [_rect(length, width, height, "flat", corner=corner, bevel=bevel)]


def build_disc(d: Draw, p: dict) -> list[Part]:
    """An ellipse with a bevelled flat top or a dome."""
    a = d.px(p["radius"])
    b = a / d.u(*p["aspect"])
    if d.chance(p["flat_chance"]):
        height = d.mm(*p["flat_height_mm"])
        return [
            Part("ellipse", (0, 0), (a, b), height=height, profile="flat", bevel=d.px(p["bevel"]))
        ]
    height = d.mm(*p["round_height_mm"])
    return [Part("ellipse", (0, 0), (a, b), height=height, profile="round", slope=d.u(*p["slope"]))]


def build_ring(d: Draw, p: dict) -> list[Part]:
    """An annulus: tape rolls, bangles, washers. ``profiles`` to choose from, else flat."""
    r_out = d.px(p["outer"])
    r_in = max(r_out - d.px(p["thickness"]), d.px(p["min_inner"]))
    height = d.mm(*p["height_mm"])
    profile = d.pick(p["profiles"]) if "profiles" in p else "flat"
    bevel = d.px(p["bevel"]) if "bevel" in p else p["bevel_px"]
    return [Part("ring", (0, 0), (r_in, r_out), height=height, profile=profile, bevel=bevel)]


def build_arms(d: Draw, p: dict) -> list[Part]:
    """Two bars at 70-110 degrees: the second leaves the first at its end (L) or middle (T)."""
    l1, w1 = d.px(p["first_length"]), d.px(p["first_width"])
    l2, w2 = d.px(p["second_length"]), d.px(p["second_width"])
    h = d.mm(*p["height_mm"])
    first = _rect(l1, w1, h, "flat", corner=d.px(p["corner"]), bevel=d.px(p["bevel"]))
    turn = math.pi / 2 + d.u(-p["turn_jitter"], p["turn_jitter"])
    base = l1 / 2 - w2 / 2 if p["second_at"] == "end" else d.u(*p["middle_offset"]) * l1
    # The arm starts on the first part's centre line (overlapping it by half its width).
    center = (base + l2 / 2 * math.cos(turn), l2 / 2 * math.sin(turn))
    height2 = h * d.u(*p["second_height_ratio"])
    corner2 = d.px(p["corner"])
    second = _rect(l2, w2, height2, "flat", center, turn, corner=corner2, bevel=d.px(p["bevel"]))
    return [first, second]


def build_tool(d: Draw, p: dict) -> list[Part]:
    """A round handle and a head at its end: a cross bar, an oval or a ring."""
    hl, hw = d.px(p["handle_length"]), d.px(p["handle_width"])
    handle = _rect(hl, hw, hw * PX_TO_M / d.s, "round", corner=hw / 2)
    head = d.pick(("cross", "oval", "ring"))
    if head == "cross":
        size = (d.px(p["cross_length"]), d.px(p["cross_width"]))
        height = d.mm(*p["cross_height_mm"])
        center = (hl / 2 + size[1] / 2 - d.px(2.0), 0)
        part = _rect(size[0], size[1], height, "flat", center, math.pi / 2, bevel=d.px(2.0))
    elif head == "oval":
        a, b = d.px(p["oval_a"]), d.px(p["oval_b"])
        height = d.mm(*p["oval_height_mm"])
        profile = d.pick(("flat", "round"))
        part = Part(
            "ellipse",
            (hl / 2 + a * 0.8, 0),
            (a, b),
            height=height,
            profile=profile,
            bevel=d.px(2.0),
        )
    else:
        r_out = d.px(p["ring_outer"])
        size = (r_out - d.px(p["ring_thickness"]), r_out)
        height = d.mm(*p["ring_height_mm"])
        part = Part("ring", (hl / 2 + r_out * 0.8, 0), size, height=height, bevel=d.px(1.5))
    return [handle, part]


def build_dumbbell(d: Draw, p: dict) -> list[Part]:
    """Two ellipse or ring heads on a round bar: glasses, dumbbells, bones."""
    bl, bw = d.px(p["bar_length"]), d.px(p["bar_width"])
    r = d.px(p["head_radius"])
    bar = _rect(bl, bw, d.mm(*p["bar_height_mm"]), "round", corner=bw / 2)
    kind = d.pick(("ellipse", "ring"))
    size = (r, r / d.u(*p["head_aspect"])) if kind == "ellipse" else (r - d.px(p["head_ring"]), r)
    h = d.mm(*p["head_height_mm"])
    ends = [
        Part(kind, (side * (bl / 2 + r * 0.6), 0), size, height=h, bevel=d.px(2.0))
        for side in (-1, 1)
    ]
    return [bar, *ends]


def build_flattened(d: Draw, p: dict) -> list[Part]:
    """A thick family cut from sheet material: its parts, millimetres high, flat-edged, level."""
    base = p["base"]
    parts = build_family(d.pick(base) if len(base) > 1 else base[0], d)
    h = d.mm(*p["height_mm"])
    for part in parts:
        part.height, part.bevel, part.slope = h, 1.0, 0.0
        if p.get("flat"):
            part.profile = "flat"
    return parts


@dataclass(frozen=True)
class Family:
    """An object family: its weight within its group, whether it is thin, how it is built."""

    weight: float
    thin: bool
    build: Callable[[Draw, dict], list[Part]]
    params: dict
    examples: str


# Thin objects stay millimetres high (the depth relief stays under ~4 mm even with a slope).
# Ranges are (low, high) px at Cornell's scale unless named *_mm; single numbers are fixed px.
FAMILIES: dict[str, Family] = {
    "bar": Family(0.15, False, build_bar, dict(
        width=(10, 26), round_chance=0.55, round_length=(70, 190),
        flat_length=(60, 170), flat_height_mm=(10, 25), bevel=(1, 3), slope=(-0.4, 0.4),
    ), "marker, pen, remote"),
    "box": Family(0.13, False, build_slab, dict(
        length=(44, 110), width=(30, 80), height_mm=(20, 60), corner=(1, 6), bevel=(1.5, 4),
    ), "boxes"),
    "disc": Family(0.12, False, build_disc, dict(
        radius=(15, 45), aspect=(1.0, 1.5), flat_chance=0.5, flat_height_mm=(10, 35),
        bevel=(1, 4), round_height_mm=(20, 40), slope=(-0.3, 0.3),
    ), "puck, lid, mouse (dome)"),
    "ring": Family(0.1, False, build_ring, dict(
        outer=(24, 48), thickness=(6, 16), min_inner=13, height_mm=(10, 45),
        profiles=("flat", "round"), bevel=1.5,
    ), "tape roll, bangle"),
    "L": Family(0.1, False, build_arms, dict(
        first_length=(60, 130), first_width=(14, 30), second_length=(40, 100),
        second_width=(14, 28), height_mm=(10, 35), corner=(1, 4), bevel=2.0, turn_jitter=0.35,
        second_at="end", second_height_ratio=(0.8, 1.2),
    ), "L brackets, set squares"),
    "T": Family(0.1, False, build_arms, dict(
        first_length=(60, 130), first_width=(14, 30), second_length=(40, 100),
        second_width=(14, 28), height_mm=(10, 35), corner=(1, 4), bevel=2.0, turn_jitter=0.35,
        second_at="middle", middle_offset=(-0.25, 0.25), second_height_ratio=(0.8, 1.2),
    ), "T shapes"),
    "tool": Family(0.2, False, build_tool, dict(
        handle_length=(60, 130), handle_width=(10, 20),
        cross_length=(40, 80), cross_width=(14, 28), cross_height_mm=(15, 35),
        oval_a=(18, 35), oval_b=(12, 25), oval_height_mm=(10, 30),
        ring_outer=(20, 28), ring_thickness=(6, 9), ring_height_mm=(8, 20),
    ), "hammer, brush, spatula, key-like ring"),
    "dumbbell": Family(0.1, False, build_dumbbell, dict(
        bar_length=(50, 110), bar_width=(8, 16), head_radius=(14, 26), bar_height_mm=(8, 20),
        head_aspect=(1.0, 1.3), head_ring=(5, 8), head_height_mm=(12, 35),
    ), "glasses, dumbbell, bone"),
    "card": Family(0.3, True, build_slab, dict(
        length=(45, 90), width=(28, 55), height_mm=(0.3, 1.5), corner=(1, 5), bevel_px=1.0,
    ), "cards"),
    "sheet": Family(0.15, True, build_slab, dict(
        length=(70, 120), width=(50, 90), height_mm=(0.2, 1.0), corner=(0, 2), bevel_px=1.0,
    ), "paper, sheets"),
    "washer": Family(0.2, True, build_ring, dict(
        outer=(18, 42), thickness=(6, 14), min_inner=12, height_mm=(0.8, 2.5), bevel_px=1.0,
    ), "flat washers"),
    "bracket": Family(0.2, True, build_flattened, dict(
        base=("L", "T"), height_mm=(0.8, 2.5),
    ), "a thin L or T cut from sheet metal / card"),
    "key": Family(0.15, True, build_flattened, dict(
        base=("tool",), height_mm=(1.0, 2.5), flat=True,
    ), "key, spatula, comb"),
}  # fmt: skip

# Family -> weight within its group, in table order (the order rng.choice draws from).
THICK_FAMILIES = {name: f.weight for name, f in FAMILIES.items() if not f.thin}
THIN_FAMILIES = {name: f.weight for name, f in FAMILIES.items() if f.thin}


def build_family(family: str, d: Draw) -> list[Part]:
    """Parts of one object of ``family``; lengths px at scale ``d.s``, heights m."""
    if family not in FAMILIES:
        raise ValueError(f"unknown object family {family!r} (known: {', '.join(FAMILIES)})")
    entry = FAMILIES[family]
    return entry.build(d, entry.params)


# --------------------------------------------------------------------------------------------
# Colours and textures
# --------------------------------------------------------------------------------------------


def hsv(h: float, s: float, v: float) -> tuple[float, float, float]:
    return colorsys.hsv_to_rgb(h % 1.0, float(np.clip(s, 0, 1)), float(np.clip(v, 0, 1)))


def _object_color(rng: np.random.Generator) -> tuple[float, float, float]:
    """A colour for a part: often dark or saturated (Cornell's objects on a white table)."""
    kind = rng.random()
    if kind < 0.25:  # black / dark grey plastic
        return hsv(rng.random(), rng.uniform(0, 0.3), rng.uniform(0.06, 0.22))
    if kind < 0.75:  # saturated
        return hsv(rng.random(), rng.uniform(0.45, 0.95), rng.uniform(0.3, 0.9))
    return hsv(rng.random(), rng.uniform(0.1, 0.45), rng.uniform(0.25, 0.75))  # muted


def _paint(rng: np.random.Generator, part: Part, scale: float) -> Part:
    """Give a part a colour, a second colour and a texture."""
    part.color = _object_color(rng)
    part.color2 = _object_color(rng) if rng.random() < 0.6 else tuple(c * 0.45 for c in part.color)
    part.texture = str(
        rng.choice(["solid", "stripes", "checks", "noise", "label"], p=[0.35, 0.2, 0.1, 0.2, 0.15])
    )
    part.period = float(rng.uniform(4, 14) * scale)
    part.texture_angle = float(rng.uniform(0, math.pi))
    part.gloss = float(rng.choice([0.0, rng.uniform(0.05, 0.35)], p=[0.5, 0.5]))
    return part


def sample_object(rng: np.random.Generator, object_id: int, thin: bool, scale: float) -> ObjectSpec:
    """Draw one object (its family from ``THIN_FAMILIES`` or ``THICK_FAMILIES``) at image scale ``scale``."""
    families = THIN_FAMILIES if thin else THICK_FAMILIES
    family = str(rng.choice(list(families), p=list(families.values())))
    parts = [_paint(rng, p, scale) for p in build_family(family, Draw(rng, scale))]
    if rng.random() < 0.4:  # one colour for the whole object, as many real objects have
        for p in parts[1:]:
            p.color, p.color2, p.texture = parts[0].color, parts[0].color2, parts[0].texture
    # Centre the object on its parts' bounding box so that poses rotate it about its middle.
    extents = np.array([[p.center[0], p.center[1]] for p in parts])
    offset = (extents.max(0) + extents.min(0)) / 2
    for p in parts:
        p.center = (float(p.center[0] - offset[0]), float(p.center[1] - offset[1]))
    return ObjectSpec(object_id, family, thin, parts, int(rng.integers(2**31)))
