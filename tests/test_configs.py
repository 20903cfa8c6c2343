"""The configuration itself: schemas, one address per parameter, unknown keys, named files exist."""

import re

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from conftest import CONF, ROOT
from vergnet.cli import UsageError, preflight
from vergnet.configs import ConfigKeyError, check_overrides
from vergnet.data.lowlight import LowLightConfig
from vergnet.grasp_maps import DecodeConfig

OPTIONAL = {"conf/local/default.yaml"}  # git-ignored machine overrides


def compose_train(*overrides: str):
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose("train", overrides=list(overrides))


def test_every_config_file_a_comment_or_doc_names_exists():
    pattern = re.compile(r"conf/[A-Za-z0-9_./-]+\.yaml")
    named = set()
    for path in [*CONF.rglob("*.yaml"), *(ROOT / "src").rglob("*.py"), ROOT / "README.md"]:
        named |= {(m, path) for m in pattern.findall(path.read_text())}
    missing = sorted(f"{m} (named in {p.relative_to(ROOT)})" for m, p in named
                     if m not in OPTIONAL and not (ROOT / m).is_file())  # fmt: skip
    assert not missing, missing
    assert len(named) > 5  # the scan does find references


def test_defaults_live_in_the_dataclasses():
    cfg = compose_train()
    assert OmegaConf.to_container(cfg.decode) == DecodeConfig().to_dict()
    low = OmegaConf.to_container(cfg.lowlight)
    assert low == {**LowLightConfig().__dict__, "mode": "gamma", "gamma": 1.5}
    assert cfg.data.lowlight == cfg.lowlight  # the data config reads the one lowlight node


def test_gamma_presets_differ_only_in_gamma():
    base = OmegaConf.to_container(compose_train("lowlight=g1.5").lowlight)
    for g in (1.2, 1.8):
        other = OmegaConf.to_container(compose_train(f"lowlight=g{g}").lowlight)
        assert {k for k in base if base[k] != other[k]} == {"gamma"} and other["gamma"] == g


@pytest.mark.parametrize(
    "override",
    [
        "decode.min_distnace=5",
        "lowlight.gama=1.2",
        "loss.lamda=2",
        "data.lowlight.gamma=1.8",
    ],
)
def test_misspelled_keys_do_not_compose(override):
    with pytest.raises(ConfigCompositionException):
        compose_train(override)


@pytest.mark.parametrize(
    "override, message",
    [
        ("+optimizer.lrr=0.1", "torch.optim.Adam has no parameter 'lrr' (did you mean 'lr'?)"),
        ("+scheduler.eta_mn=0.1", "has no parameter 'eta_mn'"),
        ("+foo=1", "top-level key that nothing reads"),
        ("+sed=3", "did you mean 'seed'"),
        ("+decode.foo=1", "adds a key that nothing reads"),
        ("+loss.lamda=2", "did you mean 'lam'"),
    ],
)
def test_plus_keys_that_nothing_reads_are_refused(override, message):
    cfg = compose_train(override)
    with pytest.raises(ConfigKeyError, match=re.escape(message)):
        check_overrides(cfg, [override])


def test_plus_keys_that_are_read_pass():
    for override in ("+ablation=rgbd_bfe", "+trainer.gradient_clip_algorithm=value",
                     "+optimizer.amsgrad=true", "++seed=3"):  # fmt: skip
        check_overrides(compose_train(override), [override])


@pytest.mark.parametrize(
    "argv, message",
    [
        (["train.py", "data.lowlight.gamma=1.8"], "lowlight.gamma=1.8"),
        (["train.py", "enhancement.gamma=800"], "enhancement.smoothness_weight=800"),
        (["train.py", "data.root=/my", "data/cornell"], "data.root='/my data/cornell'"),
    ],
)
def test_preflight_explains_what_hydra_would_misread(argv, message, capsys):
    with pytest.raises(UsageError):
        preflight(argv)
    assert message in capsys.readouterr().err


def test_preflight_lets_good_command_lines_through():
    preflight(
        ["train.py", "-m", "model=vergnet,grconvnet", "lowlight.gamma=1.2", "data.root='/a b'"]
    )


def test_optimizer_and_scheduler_groups():
    cfg = compose_train("optimizer=sgd", "scheduler=none")
    assert cfg.optimizer._target_ == "torch.optim.SGD" and cfg.scheduler is None


def test_composing_a_config_does_not_import_torch():
    """--help, --cfg and shell completion compose the config: they must not pay for torch."""
    import subprocess
    import sys

    code = (
        "import sys, vergnet.configs as c; c.register(); "
        "print(sorted(m for m in ('torch', 'torchmetrics', 'lightning', 'cv2') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
