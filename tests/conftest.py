"""Shared fixtures: composed Hydra configs at toy size, and the real-sample location."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, open_dict

from vergnet.configs import register

register()  # resolvers and config schemas, as the entry points do

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
SHARED_DATA = ROOT.parent / "shared" / "data"

# A toy synthetic dataset and model: every training test finishes in seconds on 2 cores.
TINY = [
    "data.synthetic.num_images=16",
    "++data.synthetic.image_size=[120,160]",
    "data.input_size=64",
    "data.crop_size=100",
    "data.batch_size=4",
    "data.split.train_fraction=0.75",
    "data.split.val_fraction=0.25",
    "data.verify=quick",
    "width=0.25",
    "trainer.max_epochs=1",
    "trainer.limit_train_batches=2",
    "trainer.limit_val_batches=1",
    "trainer.limit_test_batches=1",
    "trainer.accelerator=cpu",
    "trainer.devices=1",
    "trainer.enable_model_summary=false",
    "decode.min_distance=5",
    "logger=csv",
    "++callbacks.progress_bar=null",
]


@pytest.fixture(scope="session")
def data_dir(tmp_path_factory) -> Path:
    """One data dir per test session, so the toy synthetic dataset is generated once."""
    return tmp_path_factory.mktemp("data")


def compose_config(name: str, overrides: list[str], output_dir: Path, data_dir: Path) -> DictConfig:
    """Compose ``conf/<name>.yaml`` as Hydra would, with paths redirected into tmp dirs."""
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(config_name=name, overrides=overrides, return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        cfg.paths.output_dir = str(output_dir)
        cfg.paths.data_dir = str(data_dir)
        cfg.paths.log_dir = str(output_dir / "logs")
    return cfg


@pytest.fixture
def tiny_train_cfg(tmp_path, data_dir):
    """A function: extra overrides -> composed tiny train config writing into tmp_path."""

    def make(*extra: str, name: str = "train") -> DictConfig:
        return compose_config(name, [*TINY, *extra], tmp_path, data_dir)

    return make


@pytest.fixture
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real samples not found at {SHARED_DATA} (a fresh clone has no ../shared)")
    return SHARED_DATA
