"""Result tables and figures: ``python src/report.py runs=[<run or multirun dir>,...] out=<dir>``.

Thin Hydra entry point over ``vergnet.report.run_report``: collects every metrics.json,
simulation summary.json and Optuna sweep under ``runs``, writes tables/*.md|csv, figures/*.png and
report.md into ``out`` and prints the report. ``compare=[<runA>,<runB>]`` compares two runs on the
same test images instead (exact McNemar, Newcombe interval). Keys: conf/report.yaml.
"""

import hydra
from omegaconf import DictConfig

from vergnet.config import register_resolvers
from vergnet.report import run_report

register_resolvers()  # OmegaConf resolvers, before Hydra composes


@hydra.main(version_base="1.3", config_path="../conf", config_name="report")
def main(cfg: DictConfig) -> None:
    run_report(cfg)


if __name__ == "__main__":
    main()
