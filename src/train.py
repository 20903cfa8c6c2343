"""Train a grasp network: ``python src/train.py [group=option ...] [key=value ...]``.

Thin Hydra entry point over ``vergnet.training.train``; see conf/train.yaml and the README. The
training code is imported inside ``main`` so that ``--help``, ``--cfg`` and shell completion do
not pay for Lightning.
"""

import sys

import hydra
from omegaconf import DictConfig

from vergnet.cli import preflight, user_errors
from vergnet.configs import register

register()  # OmegaConf resolvers and config schemas, before Hydra composes


@hydra.main(version_base="1.3", config_path="../conf", config_name="train")
def main(cfg: DictConfig) -> float | None:
    from vergnet.training import train

    with user_errors():
        metrics = train(cfg)
    return metrics.get(cfg.get("optimized_metric"))  # for sweepers (Optuna maximises it)


if __name__ == "__main__":
    preflight(sys.argv)
    main()
