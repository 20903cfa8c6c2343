"""Evaluate a checkpoint: ``python src/eval.py ckpt_path=... [lowlight.gamma=1.8 ...]``.

Thin Hydra entry point over ``vergnet.evaluation.evaluate`` (``trainer.test`` with the evaluation
writer): metrics.json, per_image.csv and best/worst panels in the run directory. Multirun
evaluates one checkpoint under several conditions without retraining:
``python src/eval.py -m ckpt_path=... lowlight.gamma=1.2,1.5,1.8``.
"""

import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from vergnet.cli import preflight, user_errors
from vergnet.configs import register

register()  # OmegaConf resolvers and config schemas, before Hydra composes


@hydra.main(version_base="1.3", config_path="../conf", config_name="eval")
def main(cfg: DictConfig) -> float:
    from vergnet.evaluation import evaluate

    with user_errors():
        result = evaluate(cfg, overrides=list(HydraConfig.get().overrides.task))
    return result["grasp_accuracy"]


if __name__ == "__main__":
    preflight(sys.argv)
    main()
