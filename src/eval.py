"""Evaluate a checkpoint: ``python src/eval.py ckpt_path=... [data.lowlight.gamma=1.8 ...]``.

Thin Hydra entry point over ``vergnet.evaluation.evaluate``; writes metrics.json, per_image.csv
and best/worst panels into the run directory. Multirun evaluates one checkpoint under several
conditions without retraining: ``python src/eval.py -m ckpt_path=... data.lowlight.gamma=1.2,1.5,1.8``.
"""

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from vergnet.configs import register
from vergnet.evaluation import evaluate

register()  # OmegaConf resolvers and config schemas, before Hydra composes


@hydra.main(version_base="1.3", config_path="../conf", config_name="eval")
def main(cfg: DictConfig) -> float:
    result = evaluate(cfg, overrides=list(HydraConfig.get().overrides.task))
    return result["grasp_accuracy"]


if __name__ == "__main__":
    main()
