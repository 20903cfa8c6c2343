"""The robot path: numpy preprocessing equals evaluation's bit for bit, the numpy decoder equals the
torch one, the ONNX backend gives the torch backend's grasps (also in a process without torch),
every grasp lies inside the frame, depth units, threads, and what the robot path imports."""

from __future__ import annotations

import ast
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from torch import nn

from conftest import ROOT
from vergnet.checkpoint import build_network
from vergnet.data import preprocess
from vergnet.data.depth import inpaint_depth
from vergnet.decode_config import DecodeConfig
from vergnet.grasp_maps import decode_grasp_maps
from vergnet.inference import GraspDetector, frames
from vergnet.inference.threads import configure_threads, default_threads, resolve_threads
from vergnet.models.alexnet import decode_regression
from vergnet.numpy_decode import decode_grasp_maps as np_decode
from vergnet.numpy_decode import decode_regression as np_decode_regression

SRC = ROOT / "src"
# Tolerances between the two backends, frame px / rad: centres come from the same integer peak
# pixel and the same float64 matrix (1e-9); angle and opening from float32 maps that onnxruntime
# and torch compute with different kernels (~1e-6 relative; x opening_scale 150 for openings).
TOL = {"xy": 1e-6, "angle": 1e-5, "length": 1e-3, "quality": 1e-5}


def write_checkpoint(path: Path, kind: str, seed: int = 0) -> Path:
    """A checkpoint in the training format (hyper_parameters, state_dict, DataModule settings)
    of a random network whose outputs have structure (flat random maps tie at float precision)."""
    torch.manual_seed(seed)
    if kind == "vergnet":
        net_cfg = {"_target_": "vergnet.models.vergnet.VERGNet", "in_channels": 4, "channels": 8}
    else:
        net_cfg = {"_target_": "vergnet.models.alexnet.AlexNetGrasp", "in_channels": 4,
                   "width": 0.01}  # fmt: skip
    net = build_network(net_cfg)
    with torch.no_grad():
        if kind == "vergnet":  # bias-free, stronger final layer: Q varies across the map
            net.grasp_head[-1].weight.mul_(20.0)
            net.grasp_head[-1].bias.zero_()
        else:  # one grasp near the centre that follows the input
            last = [m for m in net.modules() if isinstance(m, nn.Linear)][-1]
            last.weight.mul_(0.05)
            last.bias.copy_(torch.tensor([0.5, 0.5, 0.8, 0.6, 0.2, 0.1]))
    torch.save(
        {
            "hyper_parameters": {"net": net_cfg, "model_name": kind,
                                 "decode": {"min_distance": 5, "threshold": -1e3}},
            "state_dict": {f"net.{k}": v for k, v in net.state_dict().items()},
            "datamodule_hyper_parameters": {"modality": "rgbd", "input_size": 64,
                                            "crop_size": 100, "eval_crop": "image_center",
                                            "opening_scale": 150.0},
            "epoch": 0,
            "global_step": 0,
        },
        path,
    )  # fmt: skip
    return path


def random_frame(rng, h: int, w: int, holes: bool = True):
    rgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    yy, xx = np.mgrid[0:h, 0:w]
    depth = (0.7 + 0.0002 * xx - 0.0001 * yy).astype(np.float32)
    y0, x0 = rng.integers(0, h // 2), rng.integers(0, w // 2)
    depth[y0 : y0 + h // 4, x0 : x0 + w // 4] -= 0.05  # an object standing out of the table
    if holes:
        depth[rng.random((h, w)) < 0.02] = 0.0
    return rgb, depth


# --- numpy preprocessing == evaluation's ---------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_frames_equal_data_preprocess_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    h, w = (int(v) for v in rng.integers(60, 200, 2))
    rgb8, depth = random_frame(rng, h, w)
    rgb = frames.check_rgb(rgb8)
    depth_m = frames.check_depth(depth)
    assert np.array_equal(depth_m, inpaint_depth(depth))
    for mode in ("image_center", "mask_center"):
        center = frames.label_free_center(mode, (h, w), None, depth_m)
        assert center == preprocess.choose_center(mode, (h, w), None, None, depth_m)
        crop = float(rng.uniform(40, min(h, w)))
        matrix = frames.crop_matrix(center, crop, 64)
        expected_matrix = preprocess.crop_matrix(center, crop, 64)
        assert np.array_equal(matrix, expected_matrix.numpy())
        for modality in ("rgbd", "rgb", "depth", "rgd"):  # rgd: AlexNet as published
            got = frames.prepare(rgb, depth_m, matrix, 64, modality)
            want = preprocess.prepare_frame(rgb, depth_m, expected_matrix, 64, modality)
            assert np.array_equal(got["x"], want["x"].numpy())
            assert np.array_equal(got["rgb"], want["rgb"].numpy())
    mask = np.zeros((h, w), bool)
    mask[5:30, 7:40] = True
    assert frames.label_free_center("mask_center", (h, w), mask, None) == preprocess.choose_center(
        "mask_center", (h, w), None, mask, None
    )
    assert np.allclose(
        frames.invert_affine(matrix), preprocess.invert_affine(expected_matrix).numpy(), atol=1e-12
    )


def test_valid_pixels_are_those_inside_the_frame():
    # Crop of 100 px centred at (10, 50) in a 120 x 160 frame: k = 0.64, input u -> x = 10 +
    # (u - 31.5) / 0.64, inside for u >= 31.5 - 6.4 = 25.1, i.e. columns 26..63; all rows inside.
    matrix = frames.crop_matrix((10.0, 50.0), 100, 64)
    valid = frames.valid_pixels(matrix, 64, (120, 160))
    assert valid[:, 26:].all() and not valid[:, :26].any()


# --- the numpy decoder == the torch decoder ------------------------------------------------------


def bumpy_maps(rng, b: int, size: int) -> list[np.ndarray]:
    """Q: a few Gaussian bumps plus noise; cos / sin / opening: smooth random fields."""
    yy, xx = np.mgrid[0:size, 0:size]
    q = 0.05 * rng.standard_normal((b, size, size))
    for i in range(b):
        for _ in range(4):
            cy, cx, s = rng.uniform(0, size), rng.uniform(0, size), rng.uniform(2, 6)
            q[i] += rng.uniform(0.3, 1) * np.exp(-((yy - cy) ** 2 + (xx - cx) ** 2) / (2 * s * s))
    angle = rng.uniform(-math.pi / 2, math.pi / 2, (b, 1, 1)) + 0.02 * xx
    opening = 0.2 + 0.1 * rng.random((b, size, size))
    maps = [q, np.cos(2 * angle), np.sin(2 * angle), opening]
    return [m.astype(np.float32)[:, None] for m in maps]


CONFIGS = [
    DecodeConfig(top_k=5, min_distance=5),
    DecodeConfig(top_k=3, min_distance=10, threshold=0.02, border=10, angle_smoothing="angle",
                 blur_edge="nearest", blur_truncate=4.0),  # decode=grconvnet_2020
    DecodeConfig(top_k=4, min_distance=3, quality_sigma=0, angle_sigma=0, jaw_rule="fixed"),
    DecodeConfig(top_k=2, min_distance=0, quality_sigma=1.5, opening_sigma=0.7),
]  # fmt: skip


@pytest.mark.parametrize("config", CONFIGS, ids=range(len(CONFIGS)))
def test_numpy_decoder_equals_torch(config):
    rng = np.random.default_rng(7)
    maps = bumpy_maps(rng, 3, 48)
    valid = np.ones((3, 48, 48), bool)
    valid[1, :, :20] = False  # part of image 1 lies outside its frame
    got, got_scores = np_decode(*maps, config=config, valid=valid)
    want, want_scores = decode_grasp_maps(
        *(torch.from_numpy(m) for m in maps), config=config, valid=torch.from_numpy(valid)
    )
    assert sum(len(g) for g in got) >= 3
    for g, w, gs, ws in zip(got, want, got_scores, want_scores):
        w = w.numpy()
        assert g.shape == w.shape and np.array_equal(g[:, :2], w[:, :2])  # the same peaks
        np.testing.assert_allclose(g[:, 2], w[:, 2], atol=1e-6)
        np.testing.assert_allclose(g[:, 3:], w[:, 3:], rtol=1e-5)
        np.testing.assert_allclose(gs, ws.numpy(), atol=1e-6)
    assert (got[1][:, 0] >= 20).all()  # no peak where image 1 is not valid


def test_numpy_regression_decoder_equals_torch():
    out = np.random.default_rng(0).standard_normal((4, 6)).astype(np.float32)
    got = np.stack(np_decode_regression(out, 64, 64, 150.0))
    want = decode_regression(torch.from_numpy(out), 64, 64, 150.0).numpy()
    np.testing.assert_allclose(got, want, atol=1e-5)


# --- the ONNX backend == the torch backend -------------------------------------------------------


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """{kind: (checkpoint, onnx file)} for a VERGNet and an AlexNet (both heads)."""
    pytest.importorskip("onnxruntime", reason="onnxruntime not installed (pip install '.[export]')")
    from vergnet.export import export_checkpoint

    tmp = tmp_path_factory.mktemp("exported")
    out = {}
    for kind in ("vergnet", "alexnet"):
        ckpt = write_checkpoint(tmp / f"{kind}.ckpt", kind)
        out[kind] = (ckpt, Path(export_checkpoint(ckpt, "onnx", verify=False)["path"]))
    return out


def assert_same_grasps(a, b) -> None:
    assert len(a) == len(b) and a.image_size == b.image_size
    ra, rb = a.as_array(), b.as_array()
    np.testing.assert_allclose(ra[:, :2], rb[:, :2], atol=TOL["xy"])
    np.testing.assert_allclose(ra[:, 2], rb[:, 2], atol=TOL["angle"])
    np.testing.assert_allclose(ra[:, 3:], rb[:, 3:], atol=TOL["length"])
    np.testing.assert_allclose(a.scores(), b.scores(), atol=TOL["quality"])


@pytest.mark.parametrize("kind", ["vergnet", "alexnet"])
def test_onnx_backend_gives_the_torch_grasps(exported, kind):
    ckpt, onnx_path = exported[kind]
    torch_det = GraspDetector.from_checkpoint(ckpt, device="cpu")
    onnx_det = GraspDetector.from_checkpoint(ckpt, backend="onnx")  # the export beside it
    assert GraspDetector.from_checkpoint(onnx_path).backend.name == "onnx"  # auto by suffix
    assert onnx_det.settings()["head"] == torch_det.settings()["head"]
    rng = np.random.default_rng(1)
    found = 0
    for i in range(6):
        h, w = (int(v) for v in rng.integers(90, 200, 2))
        rgb, depth = random_frame(rng, h, w)
        crop = (float(rng.uniform(0, w - 1)), float(rng.uniform(0, h - 1))) if i % 2 else None
        a = torch_det.detect(rgb, depth, top_k=5, crop=crop, return_maps=True)
        b = onnx_det.detect(rgb, depth, top_k=5, crop=crop, return_maps=True)
        assert_same_grasps(a, b)
        found += len(a)
        if kind == "vergnet":
            for key in ("quality", "angle", "opening"):
                np.testing.assert_allclose(a.maps[key], b.maps[key], atol=1e-3)
    assert found >= 6
    # A batch, too.
    batch = [random_frame(rng, 120, 160) for _ in range(3)]
    many_t = torch_det.detect([f[0] for f in batch], [f[1] for f in batch], top_k=3)
    many_o = onnx_det.detect([f[0] for f in batch], [f[1] for f in batch], top_k=3)
    for a, b in zip(many_t, many_o):
        assert_same_grasps(a, b)
    with pytest.raises(ValueError, match="enhancement head"):
        onnx_det.detect(*batch[0], return_enhanced=True)


def test_onnx_detector_runs_without_torch(exported, tmp_path):
    ckpt, onnx_path = exported["vergnet"]
    rgb, depth = random_frame(np.random.default_rng(3), 120, 160)
    np.save(tmp_path / "rgb.npy", rgb)
    np.save(tmp_path / "depth.npy", depth)
    script = f"""
import sys, json
sys.modules["torch"] = None  # any import of torch now fails
import numpy as np
from vergnet.inference import GraspDetector
det = GraspDetector.from_checkpoint({str(onnx_path)!r})
rgb, depth = np.load({str(tmp_path / "rgb.npy")!r}), np.load({str(tmp_path / "depth.npy")!r})
print(json.dumps({{"rows": det.detect(rgb, depth, top_k=4).as_array().tolist(),
                  "vergnet": sorted(m for m in sys.modules if m.startswith("vergnet"))}}))
"""
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
        env={**os.environ, "PYTHONPATH": str(SRC)},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.splitlines()[-1])
    want = GraspDetector.from_checkpoint(ckpt, device="cpu").detect(rgb, depth, top_k=4)
    got = np.array(result["rows"])
    assert got.shape == (4, 5)
    np.testing.assert_allclose(got[:, :2], want.as_array()[:, :2], atol=TOL["xy"])
    np.testing.assert_allclose(got[:, 2:], want.as_array()[:, 2:], atol=TOL["length"])
    assert "vergnet.inference.torch_backend" not in result["vergnet"]


def test_onnx_file_errors_name_the_file(exported, tmp_path):
    ckpt, onnx_path = exported["vergnet"]
    lonely = tmp_path / "other.ckpt"
    lonely.write_bytes(ckpt.read_bytes())
    with pytest.raises(ValueError, match=r"other\.onnx: no such file.*src/export\.py"):
        GraspDetector.from_checkpoint(lonely, backend="onnx")
    copy = tmp_path / "copy.onnx"
    copy.write_bytes(onnx_path.read_bytes())
    with pytest.raises(ValueError, match=r"copy\.onnx\.json: no sidecar"):
        GraspDetector.from_checkpoint(copy)
    Path(f"{copy}.json").write_text(json.dumps({"format": "onnx"}))
    with pytest.raises(ValueError, match="not a vergnet export sidecar"):
        GraspDetector.from_checkpoint(copy)
    with pytest.raises(ValueError, match="backend must be one of"):
        GraspDetector.from_checkpoint(ckpt, backend="tensorrt")


# --- every grasp inside the frame ----------------------------------------------------------------


class EdgeNet(nn.Module):
    """Stub whose Q peaks where the input is brightest and at the four input corners, i.e.
    also in the mirrored border outside the frame when the crop window reaches past it."""

    head = "maps"

    def __init__(self):
        super().__init__()
        self.gain = nn.Parameter(torch.ones(()))

    def forward(self, x, rgb_dark=None):
        b, _, h, w = x.shape
        corner = torch.zeros(1, 1, h, w)
        corner[..., :3, :3] = corner[..., :3, -3:] = corner[..., -3:, :3] = corner[
            ..., -3:, -3:
        ] = 5
        q = x[:, -1:] * self.gain + corner
        return {"quality": q, "cos": x[:, -2:-1], "sin": x[:, -3:-2], "opening": 0.1 + 0 * q}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    h=st.integers(16, 140),
    w=st.integers(16, 140),
    crop_size=st.one_of(st.none(), st.floats(20, 200)),
    cx=st.floats(0, 1),
    cy=st.floats(0, 1),
    explicit=st.booleans(),
    seed=st.integers(0, 1000),
)
def test_every_grasp_lies_inside_the_frame(h, w, crop_size, cx, cy, explicit, seed):
    detector = GraspDetector(
        EdgeNet(), "rgbd", 32, crop_size=crop_size, decode={"min_distance": 2, "threshold": -1e3}
    )
    rgb, depth = random_frame(np.random.default_rng(seed), h, w, holes=False)
    crop = (cx * (w - 1), cy * (h - 1)) if explicit else None
    try:
        det = detector.detect(rgb, depth, top_k=8, crop=crop)
    except ValueError as err:  # only the documented refusals
        assert crop_size is not None and min(h, w) < 0.5 * crop_size, err
        return
    rows = det.as_array()
    assert len(rows) >= 1
    assert np.all((rows[:, 0] >= 0) & (rows[:, 0] <= w - 1)), rows
    assert np.all((rows[:, 1] >= 0) & (rows[:, 1] <= h - 1)), rows
    assert det.dropped == 0  # the decoder never picked a peak outside the frame


def test_regressed_grasp_outside_the_frame_is_dropped_and_counted():
    from vergnet.models import AlexNetGrasp

    net = AlexNetGrasp(4, width=0.01)
    last = [m for m in net.modules() if isinstance(m, nn.Linear)][-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.copy_(torch.tensor([-0.4, 0.5, 1.0, 0.0, 0.2, 0.1]))  # x = -0.4 S: outside
    det = GraspDetector(net, "rgbd", 64, crop_size=100).detect(
        *random_frame(np.random.default_rng(0), 120, 160)
    )
    assert len(det) == 0 and det.dropped == 1 and det.to_dict()["dropped_outside_frame"] == 1


# --- depth units ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "median, unit",
    [(0.1, "m"), (0.7, "m"), (3.0, "m"), (10.0, "cm"), (70.0, "cm"), (99.0, "cm"),
     (301.0, "mm"), (700.0, "mm"), (3000.0, "mm"), (100.0, None), (250.0, None), (300.0, None),
     (0.05, None), (5.0, None), (9.9, None), (3001.0, None)],
)  # fmt: skip
def test_auto_depth_unit_ranges(median, unit):
    if unit is None:
        with pytest.raises(ValueError, match="ambiguous|fits no unit"):
            frames.depth_unit_of(median)
    else:
        assert frames.depth_unit_of(median) == unit


def test_every_unit_gives_the_same_metres():
    _, depth = random_frame(np.random.default_rng(0), 60, 80)  # 0.65-0.72 m, 2 % holes
    metres = frames.check_depth(depth)
    for unit, factor in (("cm", 100.0), ("mm", 1000.0)):
        for stated in (unit, "auto"):
            got = frames.check_depth(depth * factor, stated)
            np.testing.assert_allclose(got, metres, rtol=1e-6)
    integer_mm = np.rint(depth * 1000).astype(np.uint16)
    np.testing.assert_allclose(frames.check_depth(integer_mm, "auto"), metres, atol=6e-4)
    with pytest.raises(ValueError, match="integer frames are usually millimetres"):
        frames.check_depth(np.full((20, 20), 250, np.uint16), "auto")  # 25 cm or 0.25 m away


# --- threads -------------------------------------------------------------------------------------


def test_thread_rule():
    assert [default_threads(c) for c in (1, 2, 3, 4, 6, 8, 16, 64)] == [1, 1, 1, 2, 3, 4, 4, 4]
    assert resolve_threads(3) == 3 and resolve_threads(None) == default_threads()
    for bad in (-1, 1.5, "2", True):
        with pytest.raises(ValueError, match="num_threads"):
            resolve_threads(bad)


def test_detector_sets_and_keeps_its_threads():
    before = torch.get_num_threads()
    try:
        assert configure_threads(2) == 2 and torch.get_num_threads() == 2
        detector = GraspDetector(EdgeNet(), "rgbd", 32, num_threads=1)
        assert torch.get_num_threads() == 1 and detector.settings()["num_threads"] == 1
        torch.set_num_threads(2)  # something else in the process changes it
        detector.detect(*random_frame(np.random.default_rng(0), 40, 40))
        assert torch.get_num_threads() == 1  # the detector runs with its own count
    finally:
        torch.set_num_threads(before)


# --- what the robot path imports -----------------------------------------------------------------

ROBOT_PATH = [
    "vergnet.inference", "vergnet.inference.detector", "vergnet.inference.frames",
    "vergnet.inference.detections", "vergnet.inference.onnx_backend",
    "vergnet.inference.torch_backend", "vergnet.inference.threads",
    "vergnet.numpy_decode", "vergnet.decode_config", "vergnet.imaging",
    "vergnet.checkpoint", "vergnet.heads", "vergnet.grasp_maps", "vergnet.grasp",
    "vergnet.models", "vergnet.models.vergnet", "vergnet.models.grconvnet",
    "vergnet.models.grconvnet2", "vergnet.models.ggcnn2", "vergnet.models.alexnet",
]  # fmt: skip
TORCH_FREE = ["vergnet.inference", "vergnet.inference.detector", "vergnet.inference.frames",
              "vergnet.inference.detections", "vergnet.inference.onnx_backend",
              "vergnet.inference.threads", "vergnet.numpy_decode", "vergnet.decode_config",
              "vergnet.imaging"]  # fmt: skip
FORBIDDEN_PROJECT = ("vergnet.training", "vergnet.evaluation", "vergnet.callbacks",
                     "vergnet.report", "vergnet.viz", "vergnet.module", "vergnet.configs",
                     "vergnet.config", "vergnet.metrics", "vergnet.prediction", "vergnet.export",
                     "vergnet.data")  # fmt: skip
FORBIDDEN_PACKAGES = ("lightning", "pytorch_lightning", "hydra", "omegaconf", "torchmetrics",
                      "matplotlib", "wandb")  # fmt: skip


def module_file(name: str) -> Path:
    base = SRC.joinpath(*name.split("."))
    return base / "__init__.py" if base.is_dir() else base.with_suffix(".py")


def imports_of(name: str) -> list[tuple[str, bool]]:
    """(imported module, at module level?) for every import statement of module ``name``,
    including those inside functions (lazy imports count too)."""
    tree = ast.parse(module_file(name).read_text())
    top = {id(node) for node in tree.body}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(a.name, id(node) in top) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            found.append((node.module, id(node) in top))
            found += [(f"{node.module}.{a.name}", id(node) in top) for a in node.names
                      if module_file(f"{node.module}.{a.name}").is_file()]  # fmt: skip
    return found


def test_robot_path_import_graph():
    """Static closure over vergnet modules: the robot path reaches no training, evaluation,
    callbacks, report, viz or data module, and no Lightning, Hydra, torchmetrics, matplotlib."""
    seen, todo = set(), list(ROBOT_PATH)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        for imported, at_top in imports_of(name):
            root = imported.split(".")[0]
            assert root not in FORBIDDEN_PACKAGES, f"{name} imports {imported}"
            if root == "vergnet" and module_file(imported).is_file():
                assert not imported.startswith(FORBIDDEN_PROJECT), f"{name} imports {imported}"
                todo.append(imported)
            if name in TORCH_FREE and at_top:
                assert root not in ("torch", "onnxruntime"), f"{name} imports {imported} at load"
                if root == "vergnet":
                    assert imported in TORCH_FREE or imported == "vergnet", (name, imported)
    assert {"vergnet.losses.grasp", "vergnet.models.blocks"} <= seen  # the closure is followed


def test_loading_a_checkpoint_imports_no_training_stack(tmp_path):
    ckpt = write_checkpoint(tmp_path / "v.ckpt", "vergnet")
    script = f"""
import sys, json
from vergnet.inference import GraspDetector
GraspDetector.from_checkpoint({str(ckpt)!r}, device="cpu")
print(json.dumps(sorted(m for m in sys.modules)))
"""
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
        env={**os.environ, "PYTHONPATH": str(SRC)},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    loaded = json.loads(done.stdout.splitlines()[-1])
    roots = {m.split(".")[0] for m in loaded}
    assert not roots & set(FORBIDDEN_PACKAGES), roots & set(FORBIDDEN_PACKAGES)
    assert not [m for m in loaded if m.startswith(FORBIDDEN_PROJECT)]
    assert "torch" in roots and "vergnet.inference.torch_backend" in loaded
