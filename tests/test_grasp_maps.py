"""Map encoding and decoding (vergnet.grasp_maps)."""

import math

import pytest
import torch

from vergnet.grasp_maps import (
    MAP_KEYS,
    DecodeConfig,
    decode_grasp_maps,
    encode_grasp_maps,
    gaussian_blur,
)
from vergnet.metrics import grasp_accuracy


def batch(maps: dict) -> list[torch.Tensor]:
    return [maps[k][None] for k in MAP_KEYS]


def test_encode_hand_case():
    # angle 0, opening 30 -> middle third spans |x - 20| <= 5; jaw 6 -> |y - 10| <= 3: 11 x 7 pixels.
    m = encode_grasp_maps(torch.tensor([[20.0, 10.0, 0.0, 30.0, 6.0]]), (24, 40))
    q = m["quality"][0]
    assert q.sum().item() == 77
    assert (
        q[10, 15] == 1 and q[10, 25] == 1 and q[10, 14] == 0 and q[13, 20] == 1 and q[14, 20] == 0
    )
    assert m["cos"][0][10, 20] == pytest.approx(1.0) and m["sin"][0][10, 20] == pytest.approx(0.0)
    assert m["opening"][0][10, 20] == pytest.approx(30 / 150)
    assert m["cos"][0][0, 0] == 0 and m["opening"][0][0, 0] == 0


def test_encode_angle_channels_and_clipping():
    m = encode_grasp_maps(
        torch.tensor([[20.0, 20.0, math.pi / 4, 300.0, 6.0]]), (40, 40), opening_scale=150
    )
    assert m["cos"][0][20, 20] == pytest.approx(0.0, abs=1e-6)
    assert m["sin"][0][20, 20] == pytest.approx(1.0)
    assert m["opening"][0][20, 20] == pytest.approx(1.0)  # 300 / 150 clipped to 1


def test_encode_empty_and_errors():
    m = encode_grasp_maps(torch.zeros(0, 5), (8, 8))
    assert all(v.sum() == 0 and v.shape == (1, 8, 8) for v in m.values())
    with pytest.raises(ValueError):
        encode_grasp_maps(torch.zeros(2, 4), (8, 8))
    with pytest.raises(ValueError):
        encode_grasp_maps(torch.zeros(1, 5), (8, 8), opening_scale=0)


def test_overlap_takes_the_most_central_rectangle():
    g = torch.tensor([[20.0, 20.0, 0.0, 30.0, 10.0], [24.0, 20.0, math.pi / 2 - 0.01, 30.0, 10.0]])
    m = encode_grasp_maps(g, (40, 48))
    # (20, 20) is the centre of the first: its angle wins there; (24, 20) the second's.
    assert m["cos"][0][20, 20] == pytest.approx(1.0)
    assert m["cos"][0][20, 24] == pytest.approx(math.cos(2 * g[1, 2].item()), abs=1e-5)
    # swapping file order changes nothing
    m2 = encode_grasp_maps(g.flip(0), (40, 48))
    for k in MAP_KEYS:
        torch.testing.assert_close(m[k], m2[k])


def test_decode_single_grasp_exact():
    g = torch.tensor([[30.0, 25.0, 0.6, 45.0, 12.0]])
    grasps, scores = decode_grasp_maps(*batch(encode_grasp_maps(g, (64, 64))))
    assert len(grasps) == 1 and grasps[0].shape == (1, 5)
    x, y, a, opening, jaw = grasps[0][0].tolist()
    assert abs(x - 30) <= 2 and abs(y - 25) <= 2
    assert a == pytest.approx(0.6, abs=1e-3)
    assert opening == pytest.approx(45.0, rel=0.02)  # one constant: no 1.34x widths
    assert jaw == pytest.approx(opening / 2)
    assert 0.2 < scores[0][0] <= 1.0


def test_round_trip_passes_the_metric():
    gen = torch.Generator().manual_seed(0)
    targets, preds = [], []
    for _ in range(20):
        n = 3
        g = torch.stack(
            [
                40 + torch.rand(n, generator=gen) * 144,
                40 + torch.rand(n, generator=gen) * 144,
                (torch.rand(n, generator=gen) - 0.5) * math.pi,
                30 + torch.rand(n, generator=gen) * 50,
                10 + torch.rand(n, generator=gen) * 20,
            ],
            1,
        )
        maps = encode_grasp_maps(g, (224, 224))
        p, _ = decode_grasp_maps(*batch(maps), DecodeConfig(jaw_rule="fixed", jaw_px=15.0))
        targets.append(g)
        preds.append(p[0])
    assert grasp_accuracy(preds, targets).item() == 1.0


def test_decode_threshold_min_distance_border_top_k():
    g = torch.tensor([[20.0, 30.0, 0.0, 30.0, 10.0], [44.0, 30.0, 0.0, 30.0, 10.0]])
    maps = batch(encode_grasp_maps(g, (60, 64)))
    two, _ = decode_grasp_maps(*maps, DecodeConfig(top_k=5, min_distance=5))
    assert two[0].shape[0] == 2
    merged, _ = decode_grasp_maps(*maps, DecodeConfig(top_k=5, min_distance=30))
    assert merged[0].shape[0] == 1
    none, _ = decode_grasp_maps(*maps, DecodeConfig(threshold=1.5))
    assert none[0].shape[0] == 0
    bordered, _ = decode_grasp_maps(*maps, DecodeConfig(top_k=5, min_distance=5, border=25))
    assert bordered[0].shape[0] == 0  # both centres lie within 25 px of the left/right edges
    fixed, _ = decode_grasp_maps(*maps, DecodeConfig(jaw_rule="fixed", jaw_px=7.0))
    assert fixed[0][0, 4].item() == 7.0


def test_decode_is_batched_and_ranked():
    g1 = torch.tensor([[20.0, 20.0, 0.0, 30.0, 10.0]])
    m1 = encode_grasp_maps(g1, (48, 48))
    q = torch.stack([m1["quality"], m1["quality"] * 0.5])
    others = [torch.stack([m1[k], m1[k]]) for k in MAP_KEYS[1:]]
    grasps, scores = decode_grasp_maps(q, *others)
    assert len(grasps) == 2
    assert scores[0][0] > scores[1][0]
    # ranking within an image: the stronger peak first
    q2 = m1["quality"].clone()
    g2 = torch.tensor([[20.0, 20.0, 0.0, 30.0, 10.0], [38.0, 38.0, 0.0, 24.0, 8.0]])
    m2 = encode_grasp_maps(g2, (48, 48))
    q2 = m2["quality"] * torch.where(torch.arange(48)[None, :, None] > 30, 1.0, 0.6)
    ranked, sc = decode_grasp_maps(
        q2[None], *(m2[k][None] for k in MAP_KEYS[1:]), DecodeConfig(top_k=2, min_distance=5)
    )
    assert ranked[0][0, 1].item() > 30 and sc[0][0] > sc[0][1]


def test_decode_config_validation_and_record():
    with pytest.raises(ValueError, match="jaw_rule"):
        DecodeConfig(jaw_rule="wide")
    with pytest.raises(ValueError, match="top_k"):
        DecodeConfig(top_k=0)
    d = DecodeConfig(min_distance=10).to_dict()
    assert d["min_distance"] == 10 and "threshold" in d and "opening_scale" in d


def test_gaussian_blur_preserves_constant_and_mass():
    x = torch.ones(1, 1, 20, 20)
    torch.testing.assert_close(gaussian_blur(x, 2.0), x)
    y = torch.zeros(1, 1, 41, 41)
    y[0, 0, 20, 20] = 1.0
    out = gaussian_blur(y, 1.5)
    assert out.sum().item() == pytest.approx(1.0, abs=1e-5)
    assert out[0, 0, 20, 20] == out.max()


def test_blurred_at_equals_full_blur_at_the_points():
    from vergnet.grasp_maps import blurred_at

    maps = torch.rand(2, 1, 30, 40, generator=torch.Generator().manual_seed(1))
    idx = torch.tensor([[0, 41, 1199], [615, 5, 39]])  # corners, edges and inside
    for sigma in (0.0, 1.0, 2.0):
        full = gaussian_blur(maps, sigma).reshape(2, -1)
        torch.testing.assert_close(blurred_at(maps, sigma, idx), torch.gather(full, 1, idx))


def test_separable_peak_picking_matches_the_2d_window():
    # two bumps 12 px apart: min_distance 10 keeps both, 13 merges them (Chebyshev window)
    yy, xx = torch.meshgrid(torch.arange(60.0), torch.arange(60.0), indexing="ij")
    q = torch.exp(-((yy - 30) ** 2 + (xx - 20) ** 2) / 8) + 0.9 * torch.exp(
        -((yy - 30) ** 2 + (xx - 32) ** 2) / 8
    )
    zeros = torch.zeros(1, 1, 60, 60)
    keep, _ = decode_grasp_maps(
        q[None, None], zeros, zeros, zeros, DecodeConfig(top_k=3, min_distance=10, quality_sigma=0)
    )
    merged, _ = decode_grasp_maps(
        q[None, None], zeros, zeros, zeros, DecodeConfig(top_k=3, min_distance=13, quality_sigma=0)
    )
    assert keep[0].shape[0] == 2 and merged[0].shape[0] == 1
    assert keep[0][0, :2].tolist() == [20.0, 30.0] and keep[0][1, :2].tolist() == [32.0, 30.0]


@pytest.mark.parametrize("d", [1, 2, 3, 7, 20])
def test_window_max_equals_max_pool(d):
    from vergnet.grasp_maps import window_max

    x = torch.randn(2, 1, 45, 50, generator=torch.Generator().manual_seed(d))
    expected = torch.nn.functional.max_pool2d(x, 2 * d + 1, stride=1, padding=d)
    torch.testing.assert_close(window_max(x, d), expected, rtol=0, atol=0)


def test_negative_opening_predictions_are_clamped_to_one_pixel():
    g = torch.tensor([[20.0, 20.0, 0.3, 30.0, 10.0]])
    maps = encode_grasp_maps(g, (40, 40))
    grasps, _ = decode_grasp_maps(
        maps["quality"][None], maps["cos"][None], maps["sin"][None], -maps["opening"][None]
    )
    assert grasps[0][0, 3].item() == 1.0 and grasps[0][0, 2].item() == pytest.approx(0.3, abs=1e-3)


# --- GR-ConvNet's decoding: border exclusion, angle-map smoothing, skimage's Gaussian ------------


def two_peaks(size: int = 40) -> list[torch.Tensor]:
    """Q = 1.0 at (x 3, y 20) and 0.8 at (x 25, y 20), 0 elsewhere; angle 0, opening 30 px."""
    q = torch.zeros(1, 1, size, size)
    q[0, 0, 20, 3], q[0, 0, 20, 25] = 1.0, 0.8
    ones, zeros = torch.ones_like(q), torch.zeros_like(q)
    return [q, ones, zeros, ones * 30 / 150]


@pytest.mark.parametrize(
    "border, expected_x",
    [(0, 3.0), (3, 3.0), (4, 25.0), (10, 25.0), (14, 25.0), (15, None)],
)
def test_border_exclusion_changes_the_pick(border, expected_x):
    # skimage's exclude_border=b drops peaks in the first / last b rows and columns: column 3 is
    # kept for b <= 3, column 25 of 40 for b <= 40 - 1 - 25 = 14.
    cfg = DecodeConfig(quality_sigma=0, min_distance=5, threshold=0.5, border=border)
    grasps, _ = decode_grasp_maps(*two_peaks(), cfg)
    if expected_x is None:
        assert grasps[0].shape[0] == 0
    else:
        assert grasps[0][0, :2].tolist() == [expected_x, 20.0]


def test_grconvnet_angle_map_smoothing_differs_from_cos_sin():
    # Angle +80 deg left of column 20, -80 deg right of it, 0 on it; Q peaks at (20, 20).
    # "angle" (GR-ConvNet) averages the angles: by symmetry exactly 0. "cos_sin" averages
    # cos 2a (w0 * 1 + (1 - w0) cos 160 deg < 0, w0 = the centre tap) and sin 2a (symmetric:
    # 0), so a = atan2(0, negative) / 2 = +-90 deg: the two rules disagree by 90 degrees.
    size = 40
    a = torch.zeros(1, 1, size, size)
    a[..., :20] = math.radians(80)
    a[..., 21:] = -math.radians(80)
    q = torch.zeros(1, 1, size, size)
    q[0, 0, 20, 20] = 1.0
    maps = [q, torch.cos(2 * a), torch.sin(2 * a), torch.full_like(q, 0.2)]
    base = dict(quality_sigma=0, min_distance=5, threshold=0.5)
    angle = decode_grasp_maps(*maps, DecodeConfig(angle_smoothing="angle", **base))[0][0]
    cos_sin = decode_grasp_maps(*maps, DecodeConfig(angle_smoothing="cos_sin", **base))[0][0]
    assert angle[0, 2].item() == pytest.approx(0.0, abs=1e-6)
    assert abs(cos_sin[0, 2].item()) == pytest.approx(math.pi / 2, abs=1e-5)
    w0 = 1 / sum(math.exp(-(t**2) / 8) for t in range(-6, 7))  # sigma 2, radius 6
    assert w0 + (1 - w0) * math.cos(math.radians(160)) < 0  # why cos_sin lands on 90 degrees
    # Away from the wrap both agree (plain +80 deg everywhere).
    flat = [q, torch.full_like(q, math.cos(math.radians(160))),
            torch.full_like(q, math.sin(math.radians(160))), maps[3]]  # fmt: skip
    for rule in ("angle", "cos_sin"):
        g = decode_grasp_maps(*flat, DecodeConfig(angle_smoothing=rule, **base))[0][0]
        assert g[0, 2].item() == pytest.approx(math.radians(80), abs=1e-5)


@pytest.mark.parametrize("sigma", [1.0, 2.0])
def test_blur_edges_match_scipy(sigma):
    ndimage = pytest.importorskip("scipy.ndimage")
    x = torch.rand(1, 1, 23, 31, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    ref = x[0, 0].numpy()
    # skimage.filters.gaussian (GR-ConvNet) = scipy with mode "nearest", truncate 4.
    nearest = gaussian_blur(x, sigma, edge="nearest", truncate=4.0)[0, 0].numpy()
    want = ndimage.gaussian_filter(ref, sigma, mode="nearest", truncate=4.0)
    assert abs(nearest - want).max() < 1e-12
    # Ours: torch's "reflect" is scipy's "mirror"; radius ceil(3 sigma) = scipy's for these sigmas.
    mirror = gaussian_blur(x, sigma)[0, 0].numpy()
    want = ndimage.gaussian_filter(ref, sigma, mode="mirror", truncate=3.0)
    assert abs(mirror - want).max() < 1e-12
    assert abs(nearest - mirror).max() > 1e-3  # the edge rule matters at the border


def test_grconvnet_decode_configs_compose(tmp_path, data_dir):
    from conftest import compose_config

    for name, distance, threshold in (("grconvnet_2020", 10, 0.02), ("grconvnet", 20, 0.2)):
        cfg = compose_config("train", [f"decode={name}"], tmp_path, data_dir)
        d = DecodeConfig(**cfg.decode)
        assert (d.min_distance, d.threshold, d.border) == (distance, threshold, distance)
        assert (d.angle_smoothing, d.blur_edge, d.blur_truncate) == ("angle", "nearest", 4.0)
        assert (d.quality_sigma, d.angle_sigma, d.opening_sigma, d.jaw_ratio) == (2, 2, 1, 0.5)
    default = DecodeConfig(**compose_config("train", [], tmp_path, data_dir).decode)
    assert default == DecodeConfig()  # the yaml holds no value of its own


def test_decode_config_is_frozen_and_checked():
    import dataclasses

    cfg = DecodeConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.top_k = 3
    assert dataclasses.replace(cfg, top_k=3).top_k == 3 and cfg.top_k == 1
    for bad, match in (({"angle_smoothing": "sin"}, "angle_smoothing"),
                       ({"blur_edge": "wrap"}, "blur_edge"), ({"blur_truncate": 0}, "truncate"),
                       ({"quality_sigma": -1}, "sigma")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            DecodeConfig(**bad)
