"""The project's own objects, for the benchmark: nothing here re-implements them.

Configs are composed from ``conf/`` with Hydra exactly as ``python src/train.py <overrides>``
composes them; networks are built from ``model.net`` by ``vergnet.checkpoint.build_network``,
training modules by ``vergnet.training.build_module``, data by instantiating ``data``. The robot
section's checkpoint is the default training job (``make train``'s VERGNet, RGB-D, 112 px,
width 0.5) after one Lightning training step: the file a robot would load.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf, open_dict
from torch import nn

from vergnet.checkpoint import build_network
from vergnet.configs import register

REPO = Path(__file__).resolve().parents[1]
CONF = REPO / "conf"

# Inference variants: name -> (config overrides, run the enhancement head).
INFER = {
    "vergnet": (["model=vergnet"], False),
    "vergnet+enh": (["model=vergnet"], True),
    "grconvnet": (["model=grconvnet"], False),
    "grconvnet2": (["model=grconvnet2"], False),
    "ggcnn2": (["model=ggcnn2"], False),
    "ggcnn2-depth": (["model=ggcnn2", "modality=depth"], False),
    "alexnet": (["model=alexnet"], False),
}
# Training variants: name -> config overrides (all RGB-D; B_FE only matters for VERGNet).
TRAIN = {
    "vergnet": ["model=vergnet", "enhancement=off"],
    "vergnet+bfe": ["model=vergnet", "enhancement=on"],
    "grconvnet": ["model=grconvnet"],
    "grconvnet2": ["model=grconvnet2"],
    "ggcnn2": ["model=ggcnn2"],
    "alexnet": ["model=alexnet"],
}


def train_config(overrides: list[str], output_dir: Path | None = None) -> DictConfig:
    """``conf/train.yaml`` composed with ``overrides``, as the training entry point composes it
    (resolvers and schemas registered, ``${hydra:...}`` resolvable, outputs in ``output_dir``)."""
    register()
    if not GlobalHydra.instance().is_initialized():
        initialize_config_dir(config_dir=str(CONF), version_base="1.3")
    cfg = compose(config_name="train", overrides=overrides, return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)
    if output_dir is not None:
        with open_dict(cfg):
            cfg.paths.output_dir = str(output_dir)
            cfg.paths.log_dir = str(Path(output_dir) / "logs")
    return cfg


def data_overrides(args, size: int, workers: int = 0) -> list[str]:
    """The benchmark's synthetic data (``--data-root``, ``--num-images``) at input ``size``."""
    out = [
        f"data.root={args.data_root}",
        f"data.synthetic.num_images={args.num_images}",
        f"data.input_size={size}",
        f"data.crop_size={args.crop_size}",
        f"data.batch_size={args.batch}",
        f"data.num_workers={workers}",
        "data.verify=quick",
    ]
    if args.image_size:
        out.append(f"++data.synthetic.image_size=[{args.image_size[0]},{args.image_size[1]}]")
    return out


def network(overrides: list[str], width: float) -> nn.Module:
    """The network ``conf/model`` describes under ``overrides`` at ``width`` (eval mode)."""
    cfg = train_config([*overrides, f"width={width}"])
    return build_network(OmegaConf.to_container(cfg.model.net, resolve=True)).eval()


def grasp_module(overrides: list[str], width: float, args, size: int):
    """The training job's GraspModule for ``overrides`` (scheduler off: it steps per batch and
    costs nothing measurable; the optimiser is the config's Adam)."""
    from vergnet.training import build_module

    cfg = train_config(
        [*overrides, f"width={width}", "scheduler=none", *data_overrides(args, size)]
    )
    return build_module(cfg)


def datamodule(args, size: int, workers: int):
    """The synthetic Cornell-format DataModule as the default training job configures it."""
    cfg = train_config(data_overrides(args, size, workers))
    dm = hydra.utils.instantiate(cfg.data, _convert_="all")
    dm.setup()
    return dm


def default_checkpoint(args, output_dir: Path) -> Path:
    """The default training job's last checkpoint after one step (``--quick``: the test suite's
    tiny sizes), trained by ``vergnet.training.train`` into ``output_dir``."""
    import json

    from vergnet.training import train

    sizes = [] if not args.quick else ["data.input_size=64", "width=0.25"]
    data = data_overrides(args, 112 if not args.quick else 64)
    overrides = [
        *[o for o in data if not o.startswith(("data.input_size", "data.crop_size"))],
        *sizes,
        "trainer.max_epochs=1",
        "trainer.limit_train_batches=1",
        "trainer.limit_val_batches=1",
        "trainer.accelerator=cpu",
        "trainer.devices=1",
        "trainer.enable_model_summary=false",
        "++trainer.enable_progress_bar=false",
        "test=false",
        "logger=none",
        "~callbacks.progress_bar",
        "~callbacks.lr_monitor",
        "~callbacks.panels",
        "~callbacks.grid_table",
    ]
    if args.quick:
        overrides.append(f"data.crop_size={args.crop_size}")
    cfg = train_config(overrides, output_dir)
    train(cfg)
    summary = json.loads((Path(output_dir) / "train_summary.json").read_text())
    return Path(summary["last_checkpoint"])
