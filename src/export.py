"""Export a checkpoint's grasp path: ``python src/export.py ckpt_path=... format=onnx|torchscript``.

Thin Hydra entry point over ``vergnet.export.export``; writes the model next to the checkpoint (or
to ``out=``) and a ``<file>.json`` sidecar with the preprocessing and decoding settings.
"""

import hydra
from omegaconf import DictConfig

from vergnet.configs import register
from vergnet.export import export

register()  # OmegaConf resolvers and config schemas, before Hydra composes


@hydra.main(version_base="1.3", config_path="../conf", config_name="export")
def main(cfg: DictConfig) -> None:
    export(cfg)


if __name__ == "__main__":
    main()
