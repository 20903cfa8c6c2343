"""Train a grasp network: ``python src/train.py [group=option ...] [key=value ...]``.

Thin Hydra entry point over ``vergnet.training.train``; see conf/train.yaml and the README.
"""

import hydra
from omegaconf import DictConfig

from vergnet.configs import register
from vergnet.training import train

register()  # OmegaConf resolvers and config schemas, before Hydra composes


@hydra.main(version_base="1.3", config_path="../conf", config_name="train")
def main(cfg: DictConfig) -> float | None:
    metrics = train(cfg)
    return metrics.get(cfg.get("optimized_metric"))  # for sweepers (Optuna maximises it)


if __name__ == "__main__":
    main()
