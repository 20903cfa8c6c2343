"""The embedded synthetic dataset: procedural tabletop scenes written in the real on-disk formats.

Cornell and Jacquard cannot be downloaded here, so this is the project's default data. Every image
shows one object on a table, seen from above by a structured-light RGB-D camera:

- objects (``objects``): a table of families built from rounded rectangles, ellipses and rings in an
  object frame (bars, boxes, discs, rings, L and T shapes, tools = handle + head, dumbbells), each
  part with its own colour, texture (stripes / checks / noise / printed label) and height profile
  (bevelled flat top, or a round cylinder / dome / torus cross-section, optionally sloping). A
  fraction (``thin_fraction``) are only millimetres high (cards, sheets, flat washers, brackets,
  keys): nearly invisible in depth, so that RGB matters and a depth / RGB / RGB-D ablation means
  something.
- each object is photographed several times (a contiguous run of image ids, like Cornell) in new
  poses (position, rotation, mirror) under new lighting and table; objects never share an id.
- rendering (``render``, ``scene``): lambertian shading of the height field plus a specular term, a
  cast shadow, an uneven illumination field, white balance, blur and sensor noise; a slightly
  tilted table (depth about 0.5-0.8 m, nearer at the bottom of the image, like Cornell's camera
  looking down and forward), sometimes with the table's edge and the floor behind it.
- depth sensor (``scene``): noise and quantisation growing with the square of the distance, holes
  at depth edges, in the projector's shadow beside tall objects and as random dropouts. Cornell
  ``d.tiff`` stores holes as 0 (the reader inpaints zeros); Jacquard's ``_stereo_depth.tiff``
  stores them as -1 and ``_perfect_depth.tiff`` is the clean depth.
- grasps (``grasps``): antipodal parallel-jaw grasps measured on the object mask; negatives are
  rejected candidates (too wide, fingers on the object, contacts outside the friction cone) and
  rectangles beside the object.
- files (``generate``): each format's own writer (``vergnet.data.formats``).

Lengths are defined at Cornell's scale (480 image rows) and multiplied by ``s = min(H, W) / 480``.
Everything is drawn from ``numpy.random.default_rng`` streams keyed by (seed, what, index), so the
same parameters give byte-identical files, whatever the number of worker processes.
``ensure_synthetic`` caches a dataset under ``<root>/<layout>-<hash of the parameters>/``;
``manifest.json``, written last, marks a complete dataset.

CLI: ``python -m vergnet.data.synthetic --out data/synthetic --num-images 300 --layout cornell``.
"""

from vergnet.data.jacquard import generated_object_name as jacquard_object_name
from vergnet.data.synthetic.generate import (
    GENERATOR_VERSION,
    ID_MAP,
    LAYOUTS,
    MANIFEST,
    cache_name,
    ensure_synthetic,
    generate_synthetic,
    image_objects,
    iter_scenes,
    object_specs,
    params_key,
)
from vergnet.data.synthetic.grasps import (
    JAW_RANGE,
    MAX_OPENING,
    MIN_OPENING,
    NEGATIVES_RANGE,
    POSITIVES_RANGE,
    sample_grasps,
)
from vergnet.data.synthetic.objects import (
    FAMILIES,
    THICK_FAMILIES,
    THIN_FAMILIES,
    ObjectSpec,
    Part,
    sample_object,
)
from vergnet.data.synthetic.render import Pose, render_object
from vergnet.data.synthetic.scene import STYLES, LayoutStyle, Scene, make_scene

__all__ = [
    "FAMILIES",
    "GENERATOR_VERSION",
    "ID_MAP",
    "JAW_RANGE",
    "LAYOUTS",
    "MANIFEST",
    "MAX_OPENING",
    "MIN_OPENING",
    "NEGATIVES_RANGE",
    "POSITIVES_RANGE",
    "STYLES",
    "THICK_FAMILIES",
    "THIN_FAMILIES",
    "LayoutStyle",
    "ObjectSpec",
    "Part",
    "Pose",
    "Scene",
    "cache_name",
    "ensure_synthetic",
    "generate_synthetic",
    "image_objects",
    "iter_scenes",
    "jacquard_object_name",
    "make_scene",
    "object_specs",
    "params_key",
    "render_object",
    "sample_grasps",
    "sample_object",
]
