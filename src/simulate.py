"""Grasp in simulation: ``python src/simulate.py ckpt_path=... [sim.scene=clutter lowlight=g1.8 ...]``.

Thin Hydra entry point over ``vergnet.sim.runner.simulate``; see conf/simulate.yaml and the
README section "Robot experiment in simulation". Returns the success rate (for sweepers). The
simulator is imported inside ``main`` so that ``--help`` and ``--cfg`` do not pay for it.
"""

import sys

import hydra
from omegaconf import DictConfig

from vergnet.cli import preflight, user_errors
from vergnet.configs import register

register()  # OmegaConf resolvers and config schemas, before Hydra composes


@hydra.main(version_base="1.3", config_path="../conf", config_name="simulate")
def main(cfg: DictConfig) -> float:
    from vergnet.sim.runner import simulate

    with user_errors():
        summary = simulate(cfg)
    return summary["success_rate"]


if __name__ == "__main__":
    preflight(sys.argv)
    main()
