"""Tests for vergnet.models: shapes, parameter counts, VERGNet's enhancement branch, the AlexNet
regression encoding, and the Hydra model configs."""

from __future__ import annotations

import math
from pathlib import Path

import hydra.utils
import pytest
import torch
from omegaconf import OmegaConf

from vergnet.heads import has_enhancement, head_of
from vergnet.models import (
    GGCNN2,
    MODEL_NAMES,
    MODELS,
    AlexNetGrasp,
    GRConvNet,
    GRConvNet2,
    VERGNet,
    count_parameters,
    decode_regression,
    encode_regression,
)
from vergnet.models.blocks import MAP_KEYS, CAResidualBlock, CoordinateAttention
from vergnet.models.vergnet import apply_curves

CONF_DIR = Path(__file__).resolve().parents[1] / "conf" / "model"
MAP_MODELS = [VERGNet, GRConvNet, GRConvNet2, GGCNN2]
MODALITY_CHANNELS = {"depth": 1, "rgb": 3, "rgbd": 4}


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


# ----------------------------------------------------------------------------- shapes


@pytest.mark.parametrize("channels", [1, 3, 4])
@pytest.mark.parametrize("cls", MAP_MODELS, ids=lambda c: c.__name__)
def test_map_models_output_maps_at_input_resolution(cls, channels):
    net = cls(in_channels=channels).eval()
    with torch.no_grad():
        out = net(torch.rand(2, channels, 64, 64))
    assert tuple(out) == MAP_KEYS  # no enhancement outputs without rgb_dark, for any model
    for value in out.values():
        assert value.shape == (2, 1, 64, 64)
        assert torch.isfinite(value).all()
    assert head_of(net).name == "maps"
    assert has_enhancement(net) == (cls is VERGNet)


@pytest.mark.parametrize("cls", MAP_MODELS, ids=lambda c: c.__name__)
def test_map_models_non_square_and_ignore_rgb_dark(cls):
    net = cls(in_channels=4).eval()
    x = torch.rand(1, 4, 32, 48)
    with torch.no_grad():
        plain = net(x)
        with_dark = net(x, rgb_dark=torch.rand(1, 3, 32, 48))
    for key in MAP_KEYS:
        assert plain[key].shape == (1, 1, 32, 48)
        # Grasp maps never depend on the low-light RGB (VERGNet's branch only feeds losses).
        torch.testing.assert_close(plain[key], with_dark[key])


def test_ggcnn2_any_size_gives_input_resolution():
    net = GGCNN2().eval()
    with torch.no_grad():
        out = net(torch.rand(1, 1, 50, 66))  # not divisible by 4
    assert all(v.shape == (1, 1, 50, 66) for v in out.values())


@pytest.mark.parametrize("channels", [1, 3, 4])
def test_alexnet_regresses_one_grasp(channels):
    net = AlexNetGrasp(in_channels=channels, width=0.05).eval()
    assert head_of(net).name == "regression" and not has_enhancement(net)
    with torch.no_grad():
        out = net(torch.rand(2, channels, 64, 64))
        other = net(torch.rand(1, channels, 96, 128), rgb_dark=torch.rand(1, 3, 96, 128))
    assert list(out) == ["grasp"] and out["grasp"].shape == (2, 6)
    assert other["grasp"].shape == (1, 6)  # adaptive pooling: any size >= 63 works


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ValueError, match="channels"):
        GRConvNet(in_channels=4, channels=8)(torch.rand(1, 3, 64, 64))
    with pytest.raises(ValueError, match="divisible by 4"):
        VERGNet(channels=8)(torch.rand(1, 4, 66, 64))
    with pytest.raises(ValueError, match="rgb_dark"):
        VERGNet(channels=8)(torch.rand(1, 4, 64, 64), rgb_dark=torch.rand(1, 3, 32, 32))
    with pytest.raises(ValueError, match="Tensor"):
        GGCNN2()(torch.rand(1, 64, 64))
    with pytest.raises(ValueError, match="at least"):
        AlexNetGrasp(width=0.05)(torch.rand(1, 4, 32, 32))


# ----------------------------------------------------------------------------- parameter counts


def test_grconvnet_parameter_count_matches_publication():
    # Published count for RGB-D, channel size 32.
    assert count_parameters(GRConvNet(in_channels=4, channels=32)) == 1_900_900
    assert count_parameters(GRConvNet2(in_channels=4, channels=32)) == 1_900_900  # dropout: none
    # Each input channel beyond the first adds one 9x9 filter slice per output channel: 32 * 81.
    assert count_parameters(GRConvNet(in_channels=1)) == 1_900_900 - 3 * 32 * 81


def test_ggcnn2_parameter_count():
    # 66,676, by hand (weights + biases, filter sizes 16, 16, 32, 16):
    #   11x11 1->16: 1952; three 5x5 16->16: 3 * 6416; 5x5 16->32 (dil 2): 12832;
    #   5x5 32->32 (dil 4): 25632; 3x3 32->16: 4624; 3x3 16->16: 2320; four 1x1 16->1: 68.
    # This is the "66 k parameters" Morrison et al. report for GG-CNN2.
    hand = 1952 + 3 * 6416 + 12832 + 25632 + 4624 + 2320 + 4 * 17
    assert hand == 66_676
    assert count_parameters(GGCNN2(in_channels=1)) == hand


def test_count_parameters_counts_weights_not_buffers():
    bn = torch.nn.BatchNorm2d(8)  # 16 parameters, 17 buffer values (means, vars, counter)
    assert count_parameters(bn) == 16
    bn.weight.requires_grad_(False)
    assert count_parameters(bn, trainable_only=True) == 8


# ----------------------------------------------------------------------------- blocks


def test_coordinate_attention_reference_and_width():
    ca = CoordinateAttention(128)
    assert ca.conv1.out_channels == 8  # mip = max(8, 128 // 32)
    assert CoordinateAttention(512).conv1.out_channels == 16
    # With zero weights in the two output convs the attention is the constant sigmoid(bias):
    # out = x * sigmoid(b_h) * sigmoid(b_w), per channel.
    for conv, value in ((ca.conv_h, 0.3), (ca.conv_w, -1.2)):
        torch.nn.init.zeros_(conv.weight)
        torch.nn.init.constant_(conv.bias, value)
    x = torch.randn(2, 128, 5, 7)
    expected = x * torch.sigmoid(torch.tensor(0.3)) * torch.sigmoid(torch.tensor(-1.2))
    torch.testing.assert_close(ca(x), expected)


def test_coordinate_attention_is_directional():
    # a_h varies only along H and a_w only along W: the output / input ratio is rank one per channel.
    ca = CoordinateAttention(16).eval()
    x = torch.rand(1, 16, 6, 9) + 0.5
    ratio = (ca(x) / x)[0]  # [C, H, W] = a_h[c, h] * a_w[c, w]
    rank = torch.linalg.matrix_rank(ratio.double(), rtol=1e-4)
    assert (rank == 1).all()


def test_ca_residual_block_shape_and_nonnegative_output():
    block = CAResidualBlock(32)
    y = block(torch.randn(2, 32, 9, 11))
    assert y.shape == (2, 32, 9, 11)
    assert (y >= 0).all()  # Eq. 6 ends with a CBL, i.e. a ReLU


# ----------------------------------------------------------------------------- VERGNet enhancement


def test_vergnet_runs_enhancement_head_only_with_rgb_dark():
    net = VERGNet(in_channels=4).eval()
    calls = []
    net.enhance_head.register_forward_hook(lambda *_: calls.append(1))
    x = torch.rand(2, 4, 32, 32)
    with torch.no_grad():
        out = net(x)
        assert calls == [] and "enhanced" not in out and "curves" not in out
        out = net(x, rgb_dark=torch.rand(2, 3, 32, 32))
    assert calls == [1]
    assert out["enhanced"].shape == (2, 3, 32, 32)
    assert out["curves"].shape == (2, 24, 32, 32)


@pytest.mark.parametrize(
    ("shared", "iterations", "expected"), [(False, 8, 24), (True, 8, 3), (False, 4, 12)]
)
def test_vergnet_curve_channels(shared, iterations, expected):
    net = VERGNet(in_channels=1, channels=8, curve_iterations=iterations, shared_curve=shared)
    out = net(torch.rand(1, 1, 16, 16), rgb_dark=torch.rand(1, 3, 16, 16))
    assert out["curves"].shape == (1, expected, 16, 16)


def _constant_curves(net: VERGNet, values: torch.Tensor) -> None:
    """Make the curve map constant: zero conv weights, bias = atanh(values) so tanh gives values."""
    conv = net.enhance_head[2]
    torch.nn.init.zeros_(conv.weight)
    with torch.no_grad():
        conv.bias.copy_(torch.atanh(values))


@pytest.mark.parametrize("shared", [False, True])
def test_curve_iteration_matches_hand_iteration(shared):
    iterations = 8
    net = VERGNet(in_channels=4, channels=8, curve_iterations=iterations, shared_curve=shared)
    n_maps = 1 if shared else iterations
    a = torch.linspace(-0.9, 0.9, 3 * n_maps)  # A for (iteration, channel) in that order
    _constant_curves(net, a)
    rgb = torch.tensor([0.05, 0.3, 0.8]).view(1, 3, 1, 1).expand(1, 3, 8, 8).contiguous()
    with torch.no_grad():
        out = net(torch.rand(1, 4, 8, 8), rgb_dark=rgb)
    torch.testing.assert_close(out["curves"][0, :, 0, 0], a)
    for c, f0 in enumerate([0.05, 0.3, 0.8]):
        f = f0
        for n in range(iterations):
            alpha = a[3 * (0 if shared else n) + c].item()
            f = f + alpha * f * (1 - f)  # Eq. 7
        torch.testing.assert_close(out["enhanced"][0, c], torch.full((8, 8), f))


def test_enhanced_stays_in_unit_interval():
    net = VERGNet(in_channels=4, channels=8)
    rgb = torch.rand(2, 3, 16, 16)
    rgb[:, :, 0, 0], rgb[:, :, 0, 1] = 0.0, 1.0  # the fixed points
    # Saturated curves (|A| -> 1 with both signs) are the extreme case of the property.
    _constant_curves(net, torch.tensor([0.999999, -0.999999, 0.999999] * 8))
    out = net(torch.rand(2, 4, 16, 16), rgb_dark=rgb)
    assert out["enhanced"].min() >= 0.0 and out["enhanced"].max() <= 1.0
    # And for arbitrary per-pixel curves in [-1, 1].
    curves = torch.rand(2, 24, 16, 16) * 2 - 1
    enhanced = apply_curves(rgb, curves, 8)
    assert enhanced.min() >= 0.0 and enhanced.max() <= 1.0
    # Positive curves brighten, negative darken (monotone in A).
    assert (apply_curves(rgb, curves.abs(), 8) >= rgb - 1e-6).all()
    assert (apply_curves(rgb, -curves.abs(), 8) <= rgb + 1e-6).all()


def test_enhancement_gradient_reaches_stem_but_not_grasp_head():
    net = VERGNet(in_channels=4, channels=8)
    out = net(torch.rand(2, 4, 16, 16), rgb_dark=torch.rand(2, 3, 16, 16) * 0.3)
    (1.0 - out["enhanced"]).abs().mean().backward()
    stem_grad = net.stem[0][0].weight.grad
    assert stem_grad is not None and stem_grad.abs().sum() > 0
    assert net.grasp_head[-1].weight.grad is None  # the grasp maps are not in this loss


# ----------------------------------------------------------------------------- AlexNet encoding


def test_encode_regression_hand_values():
    g = torch.tensor([[112.0, 56.0, math.pi / 4, 75.0, 30.0]])
    target = encode_regression(g, height=224, width=224, opening_scale=150.0)
    torch.testing.assert_close(target, torch.tensor([[0.5, 0.25, 0.0, 1.0, 0.5, 0.2]]))


def test_encode_decode_regression_round_trip():
    b = 64
    g = torch.stack(
        [
            torch.rand(b) * 320,
            torch.rand(b) * 240,
            (torch.rand(b) - 0.5) * math.pi * 0.999,  # inside [-pi/2, pi/2)
            torch.rand(b) * 100 + 5,
            torch.rand(b) * 40 + 5,
        ],
        dim=1,
    )
    decoded = decode_regression(encode_regression(g, 240, 320, 150.0), 240, 320, 150.0)
    assert decoded.shape == (b, 1, 5)
    torch.testing.assert_close(decoded[:, 0], g, atol=1e-4, rtol=1e-5)


def test_decode_regression_wraps_angle_and_rejects_bad_shape():
    # cos 2a = -1, sin 2a = 0  ->  a = pi/2, which is reported as -pi/2 (range [-pi/2, pi/2)).
    row = decode_regression(torch.tensor([[0.5, 0.5, -1.0, 0.0, 0.2, 0.1]]), 100, 200)
    torch.testing.assert_close(row, torch.tensor([[[100.0, 50.0, -math.pi / 2, 30.0, 15.0]]]))
    with pytest.raises(ValueError, match="Tensor\\[B, 6\\]"):
        decode_regression(torch.zeros(2, 5), 10, 10)


# ----------------------------------------------------------------------------- configs


def _load_model_config(name: str, modality: str, width: float = 1.0):
    from vergnet.config import register_resolvers

    register_resolvers()  # in_channels, scaled (importing vergnet registers nothing)

    cfg = OmegaConf.load(CONF_DIR / f"{name}.yaml")
    return OmegaConf.merge({"data": {"modality": modality}, "width": width, "model": cfg}).model


def test_every_model_has_a_config():
    assert sorted(p.stem for p in CONF_DIR.glob("*.yaml")) == sorted(MODEL_NAMES)


@pytest.mark.parametrize("modality", ["depth", "rgb", "rgbd"])
@pytest.mark.parametrize("name", MODEL_NAMES)
def test_model_configs_instantiate(name, modality):
    cfg = _load_model_config(name, modality)
    assert cfg.name == name
    assert OmegaConf.to_container(cfg.net)["in_channels"] == "${in_channels:${data.modality}}"
    net = hydra.utils.instantiate(cfg.net)
    assert type(net) is MODELS[name]
    assert net.in_channels == MODALITY_CHANNELS[modality]


def test_width_multiplier_scales_channels():
    full = hydra.utils.instantiate(_load_model_config("vergnet", "rgbd", 1.0).net)
    half = hydra.utils.instantiate(_load_model_config("vergnet", "rgbd", 0.5).net)
    # conv weights scale with channels^2: half width has roughly a quarter of the parameters
    ratio = sum(p.numel() for p in half.parameters()) / sum(p.numel() for p in full.parameters())
    assert 0.2 < ratio < 0.3
