"""Write a low-light copy of a grasp dataset in its own format (paper Sec. IV-A).

    python src/make_lowlight.py data=cornell data.root=/data/cornell lowlight.gamma=1.8 out=/data/cornell-g1.8

RGB images are darkened with ``lowlight`` (the lowlight group; see ``vergnet.data.lowlight``),
every other file is copied unchanged, and ``<out>/lowlight_manifest.json`` records how.
``overwrite=true`` replaces an existing ``out``. The work is ``lowlight_copy.make_lowlight_copy``;
scratch folders left by an interrupted run (``.<out>.tmp-<pid>@<host>.*``) are removed by the next.
Train or evaluate on the copy with ``lowlight=none``: ``GraspDataModule`` refuses to darken it again
unless ``data.darken_dark_copy=true``.
"""

from __future__ import annotations

import json
import logging

import hydra
from hydra.utils import to_absolute_path
from omegaconf import DictConfig

from vergnet.configs import register
from vergnet.data.lowlight import LowLightConfig
from vergnet.data.lowlight_copy import make_lowlight_copy

log = logging.getLogger(__name__)

register()  # OmegaConf resolvers and config schemas, before Hydra composes


@hydra.main(config_path="../conf", config_name="make_lowlight", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    if cfg.get("lowlight") is None:
        raise ValueError("lowlight is missing: pick a lowlight group (lowlight=g1.5, ...)")
    manifest = make_lowlight_copy(
        src=to_absolute_path(cfg.data.root),
        out=to_absolute_path(cfg.out),
        fmt=cfg.data.format,
        lowlight_cfg=LowLightConfig.from_mapping(cfg.lowlight),
        overwrite=bool(cfg.overwrite),
        progress=bool(cfg.progress),
    )
    log.info("wrote %s: %s", manifest["out"], json.dumps(manifest["counts"]))
    return manifest


if __name__ == "__main__":
    main()
