"""Low-light synthesis: the paper's gamma + Gaussian model, the physical model, config, seeds."""

import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from vergnet.data.lowlight import (
    DEFAULT_NOISE_STD,
    LowLightConfig,
    apply_lowlight,
    darken,
    darken_physical,
    sample_seed,
)


def ramp(h=16, w=20, seed=0):
    """(H, W, 3) float32 in [0, 1] with values strictly inside (0, 1) and some exact ends."""
    x = np.random.default_rng(seed).uniform(0.01, 0.99, size=(h, w, 3)).astype(np.float32)
    x[0, 0] = 0.0
    x[0, 1] = 1.0
    return x


# -----------------------------------------------------------------------------
# Paper model: gamma curve


def test_gamma_curve_exact_without_noise():
    x = np.array([0.0, 0.25, 0.5, 1.0], dtype=np.float64).reshape(1, 4, 1).repeat(3, axis=2)
    out = darken(x, gamma=1.5, noise_std=0.0)
    expected = np.array([0.0, 0.125, 0.5**1.5, 1.0])  # 0.25^1.5 = 1/8, 0.5^1.5 = 0.35355...
    np.testing.assert_allclose(out[0, :, 0], expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[0, :, 2], expected, rtol=0, atol=1e-12)
    out = darken(x, gamma=2.0, noise_std=0.0)
    np.testing.assert_allclose(out[0, :, 1], [0.0, 0.0625, 0.25, 1.0], atol=1e-12)


def test_darker_for_gamma_above_one_brighter_below():
    x = ramp()
    inner = (x > 0) & (x < 1)
    for g in (1.2, 1.5, 1.8):
        assert (darken(x, gamma=g, noise_std=0)[inner] < x[inner]).all()
    assert (darken(x, gamma=0.7, noise_std=0)[inner] > x[inner]).all()
    # stronger gamma, darker image
    means = [darken(x, gamma=g, noise_std=0).mean() for g in (1.2, 1.5, 1.8)]
    assert means[0] > means[1] > means[2]


def test_output_clipped_to_unit_range():
    x = ramp()
    out = darken(x, gamma=1.5, noise_std=0.5, seed=0)
    assert out.min() >= 0.0 and out.max() <= 1.0
    assert (out == 0).any() and (out == 1).any()  # the big noise did hit both bounds
    assert (darken(x, noise_mean=2.0, noise_std=0.0) == 1.0).all()
    assert (darken(x, noise_mean=-2.0, noise_std=0.1, seed=1) == 0.0).all()
    # inputs slightly outside [0, 1] (e.g. after interpolation) are clamped, not NaN
    y = torch.tensor([-0.1, 0.5, 1.2]).view(3, 1, 1)
    out = darken(y, gamma=1.5, noise_std=0.0)
    assert torch.isfinite(out).all()
    torch.testing.assert_close(out.flatten(), torch.tensor([0.0, 0.5**1.5, 1.0]))


# -----------------------------------------------------------------------------
# Paper model: noise


def test_determinism_same_seed_same_output_different_seeds_differ():
    x = ramp()
    a, b, c = darken(x, seed=7), darken(x, seed=7), darken(x, seed=8)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.01
    # a generator seeded alike gives the same draws as the seed argument
    g = torch.Generator().manual_seed(7)
    np.testing.assert_array_equal(darken(x, generator=g), a)
    with pytest.raises(ValueError, match="seed or generator"):
        darken(x, seed=1, generator=torch.Generator())


def test_noise_statistics_match_parameters():
    gamma, mu, sigma = 1.5, 0.02, 0.05
    level = 0.5 ** (1 / gamma)  # I^g = 0.5 exactly: 10 sigma away from both clip bounds
    x = np.full((256, 256, 3), level, dtype=np.float64)
    residual = darken(x, gamma=gamma, noise_mean=mu, noise_std=sigma, seed=3) - 0.5
    # n = 196608 draws: the standard error of the mean is sigma / sqrt(n) = 1.1e-4
    assert abs(residual.mean() - mu) < 1e-3
    assert abs(residual.std() - sigma) / sigma < 0.02
    # independent per channel: channel residuals are uncorrelated
    r = residual.reshape(-1, 3)
    assert abs(np.corrcoef(r[:, 0], r[:, 1])[0, 1]) < 0.02


def test_default_noise_std_is_documented_value():
    assert DEFAULT_NOISE_STD == 0.03
    x = np.full((128, 128, 3), 0.5 ** (1 / 1.5), dtype=np.float32)
    residual = darken(x, seed=0) - 0.5
    assert abs(residual.std() - 0.03) < 0.002
    assert abs(residual.mean()) < 1e-3


def test_numpy_and_torch_inputs_keep_type_shape_dtype_and_agree():
    x = ramp()
    for arr in (x, x.astype(np.float64)):
        out = darken(arr, seed=5)
        assert isinstance(out, np.ndarray) and out.shape == arr.shape and out.dtype == arr.dtype
    t = torch.from_numpy(x).permute(2, 0, 1).contiguous()
    for ten in (t, t.double(), t.half(), t.unsqueeze(0).repeat(2, 1, 1, 1)):
        out = darken(ten, seed=5)
        assert isinstance(out, torch.Tensor) and out.shape == ten.shape and out.dtype == ten.dtype
        assert out.device == ten.device
    # noise is drawn in channel-first order: numpy HWC and torch CHW give the same image
    np.testing.assert_allclose(darken(t, seed=5).permute(1, 2, 0).numpy(), darken(x, seed=5))
    # and float32 / float64 inputs get the same noise
    np.testing.assert_allclose(darken(x.astype(np.float64), seed=5), darken(x, seed=5), atol=1e-6)


def test_input_is_not_modified():
    x = ramp()
    before = x.copy()
    darken(x, seed=0)
    darken_physical(x, seed=0)
    np.testing.assert_array_equal(x, before)


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((4, 4, 3), dtype=np.uint8), "float"),
        (np.zeros((4, 4, 4), dtype=np.float32), r"\(\.\.\., H, W, 3\)"),
        (torch.zeros(4, 4, 3), r"\[\.\.\., 3, H, W\]"),
        (torch.zeros(3, 4, 4, dtype=torch.int64), "float"),
    ],
)
def test_bad_rgb_raises(bad, match):
    with pytest.raises(ValueError, match=match):
        darken(bad)
    with pytest.raises(ValueError, match=match):
        darken_physical(bad)


def test_bad_arguments_raise_naming_them():
    x = ramp()
    with pytest.raises(ValueError, match="gamma"):
        darken(x, gamma=0)
    with pytest.raises(ValueError, match="noise_std"):
        darken(x, noise_std=-0.1)
    with pytest.raises(ValueError, match="light_level"):
        darken_physical(x, light_level=1.5)
    with pytest.raises(ValueError, match="bits"):
        darken_physical(x, bits=0)
    with pytest.raises(TypeError, match="numpy"):
        darken([[0.5, 0.5, 0.5]])


# -----------------------------------------------------------------------------
# Physical model


def test_physical_mean_is_light_level_times_input():
    x = np.linspace(0.0, 1.0, 64, dtype=np.float32)[None, :, None].repeat(512, 0).repeat(3, 2)
    out = darken_physical(x, light_level=0.25, full_well=2000, read_noise=2.0, bits=16, seed=0)
    # per column: 1536 samples, std of out <= sqrt(500 + 4) / 2000 = 0.011 -> s.e. < 3e-4
    col_mean = out.mean(axis=(0, 2))
    np.testing.assert_allclose(col_mean, 0.25 * x[0, :, 0], atol=2e-3)


def test_physical_variance_follows_shot_plus_read_noise():
    full_well, read, level = 1000.0, 3.0, 0.5
    variances = []
    for value in (0.2, 0.5, 0.9):
        x = np.full((200, 200, 3), value, dtype=np.float64)
        out = darken_physical(
            x, light_level=level, full_well=full_well, read_noise=read, bits=16, seed=1
        )
        electrons = value * level * full_well
        step = 1 / (2**16 - 1)
        expected = (electrons + read**2) / full_well**2 + step**2 / 12
        assert abs(out.var() - expected) / expected < 0.03  # 120k samples: ~0.4 % s.e.
        variances.append(out.var())
    assert variances[0] < variances[1] < variances[2]  # shot noise grows with the signal


def test_physical_quantisation_levels():
    x = np.linspace(0.0, 1.0, 4096, dtype=np.float32)[None, :, None].repeat(3, 2)
    for bits in (1, 3, 8):
        out = darken_physical(x, light_level=1.0, full_well=1e6, read_noise=0.0, bits=bits, seed=0)
        levels = 2**bits - 1
        values = np.unique(out)
        assert len(values) == 2**bits  # the full ramp reaches every code
        np.testing.assert_allclose(values, np.arange(levels + 1) / levels, atol=1e-6)
    # a dark 8-bit exposure uses only the bottom codes
    out = darken_physical(x, light_level=0.1, bits=8, seed=0)
    assert out.max() <= 0.15 and np.allclose(out * 255, np.round(out * 255), atol=1e-4)


def test_physical_determinism_and_torch_input():
    x = ramp()
    a = darken_physical(x, seed=4)
    np.testing.assert_array_equal(a, darken_physical(x, seed=4))
    assert not np.array_equal(a, darken_physical(x, seed=5))
    t = torch.from_numpy(x).permute(2, 0, 1)
    out = darken_physical(t, seed=4)
    assert out.shape == t.shape and out.dtype == t.dtype
    np.testing.assert_allclose(out.permute(1, 2, 0).numpy(), a)


# -----------------------------------------------------------------------------
# Config


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"gamma": 0.0}, "lowlight.gamma"),
        ({"gamma": float("nan")}, "lowlight.gamma"),
        ({"noise_std": -0.01}, "lowlight.noise_std"),
        ({"noise_mean": float("inf")}, "lowlight.noise_mean"),
        ({"mode": "dark"}, "lowlight.mode"),
        ({"light_level": 0.0}, "lowlight.light_level"),
        ({"light_level": 1.5}, "lowlight.light_level"),
        ({"full_well": 0}, "lowlight.full_well"),
        ({"read_noise": -1.0}, "lowlight.read_noise"),
        ({"bits": 0}, "lowlight.bits"),
        ({"bits": 8.0}, "lowlight.bits"),
        ({"bits": 17}, "lowlight.bits"),
        ({"seed": "x"}, "lowlight.seed"),
    ],
)
def test_validate_names_the_key(kwargs, key):
    with pytest.raises(ValueError, match=key):
        LowLightConfig(**kwargs).validate()
    with pytest.raises(ValueError, match=key):
        LowLightConfig.from_mapping(kwargs)


def test_from_mapping_rejects_unknown_keys_and_fills_defaults():
    with pytest.raises(ValueError, match="lowlight.gama"):
        LowLightConfig.from_mapping({"mode": "gamma", "gama": 1.5})
    cfg = LowLightConfig.from_mapping({"mode": "gamma", "gamma": 2})
    assert cfg.gamma == 2 and cfg.noise_std == DEFAULT_NOISE_STD and cfg.mode == "gamma"
    assert LowLightConfig.from_mapping(cfg.to_dict()) == cfg


def test_from_mapping_accepts_omegaconf_node():
    from omegaconf import OmegaConf

    node = OmegaConf.create({"mode": "physical", "light_level": 0.2, "bits": 10, "seed": 3})
    cfg = LowLightConfig.from_mapping(node)
    assert cfg.mode == "physical" and cfg.light_level == 0.2 and cfg.bits == 10


def test_apply_dispatches_on_mode():
    x = ramp()
    assert apply_lowlight(LowLightConfig(mode="none"), x, seed=1) is x
    t = torch.from_numpy(x).permute(2, 0, 1)
    assert apply_lowlight(LowLightConfig(mode="none"), t) is t
    g = LowLightConfig(mode="gamma", gamma=1.8, noise_mean=0.01, noise_std=0.04)
    np.testing.assert_array_equal(apply_lowlight(g, x, seed=2), darken(x, 1.8, 0.01, 0.04, seed=2))
    p = LowLightConfig(mode="physical", light_level=0.3, full_well=500, read_noise=1.0, bits=10)
    np.testing.assert_array_equal(
        apply_lowlight(p, x, seed=2), darken_physical(x, 0.3, 500, 1.0, 10, seed=2)
    )


# -----------------------------------------------------------------------------
# Per-image seeds


def test_sample_seed_is_stable_and_distinct():
    # Hard-coded: any change to the rule changes every published low-light test set.
    assert sample_seed(0, "pcd0100") == 193372736053382319
    assert sample_seed(42, "0_1a9fa4c269cfcc1b738e43095496b061") == 5352731564735595291
    assert sample_seed(0, "pcd0100") != sample_seed(1, "pcd0100")
    assert sample_seed(0, "pcd0100") != sample_seed(0, "pcd0101")
    assert 0 <= sample_seed(123, "x") < 2**63
    cfg = LowLightConfig(mode="gamma", seed=0)
    assert cfg.seed_for("pcd0100") == 193372736053382319


def test_sample_seed_is_stable_across_processes():
    code = "from vergnet.data.lowlight import sample_seed; print(sample_seed(0, 'pcd0100'))"
    env = {**os.environ, "PYTHONHASHSEED": "12345"}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert int(out.stdout.strip()) == 193372736053382319
