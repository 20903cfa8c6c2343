"""Grasp in simulation: ``python src/simulate.py ckpt_path=... [sim.scene=clutter lowlight=g1.8 ...]``.

Thin Hydra entry point over ``vergnet.sim.runner.simulate``; see conf/simulate.yaml and the
README section "Robot experiment in simulation". Returns the success rate (for sweepers).
"""

import hydra
from omegaconf import DictConfig

import vergnet  # noqa: F401  (registers the config resolvers before Hydra composes)
from vergnet.sim.runner import simulate


@hydra.main(version_base="1.3", config_path="../conf", config_name="simulate")
def main(cfg: DictConfig) -> float:
    return simulate(cfg)["success_rate"]


if __name__ == "__main__":
    main()
