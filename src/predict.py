"""Grasps for camera frames: ``python src/predict.py ckpt_path=... rgb=... depth=...`` or
``... input_dir=<Cornell / Jacquard folder> format=cornell|jacquard``.

Thin Hydra entry point over ``vergnet.prediction.predict``; writes ``<id>.json``, ``<id>.png`` and
``summary.json`` into the run directory (``logs/predict/runs/<time>_<id>/``). See conf/predict.yaml.
"""

import hydra
from omegaconf import DictConfig

from vergnet.configs import register
from vergnet.prediction import predict

register()  # OmegaConf resolvers and config schemas, before Hydra composes


@hydra.main(version_base="1.3", config_path="../conf", config_name="predict")
def main(cfg: DictConfig) -> None:
    predict(cfg)


if __name__ == "__main__":
    main()
