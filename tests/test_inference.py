"""GraspDetector and the predict job: evaluation's preprocessing, frame pixels, bad frames, CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
import torch
from torch import nn

import cli
from conftest import TINY, compose_config
from vergnet.checkpoint import load_checkpoint
from vergnet.data.cornell import discover_cornell, load_cornell
from vergnet.data.datamodule import GraspDataModule
from vergnet.data.depth import inpaint_depth
from vergnet.data.preprocess import crop_matrix, prepare_frame
from vergnet.inference import Detections, GraspDetector
from vergnet.inference.detections import transform_rows
from vergnet.prediction import predict
from vergnet.training import train

LOW = {"threshold": -1e3}  # an untrained model's Q is tiny: keep every peak


@pytest.fixture(scope="module")
def tiny(tmp_path_factory, data_dir):
    """One tiny VERGNet checkpoint (1 epoch, 2 steps) and the synthetic frames it trained on."""
    out = tmp_path_factory.mktemp("train")
    cfg = compose_config("train", [*TINY, "trainer.max_epochs=1", "test=false"], out, data_dir)
    train(cfg)
    ckpt = Path(json.loads((out / "train_summary.json").read_text())["last_checkpoint"])
    data = load_checkpoint(ckpt).data
    records = discover_cornell(next(Path(data["root"]).glob("cornell-*")))
    samples = [load_cornell(r) for r in records[:3]]
    return SimpleNamespace(ckpt=ckpt, data=data, records=records, samples=samples)


@pytest.fixture(scope="module")
def detector(tiny):
    return GraspDetector.from_checkpoint(tiny.ckpt, device="cpu", decode=LOW)


def as_uint8(rgb: np.ndarray) -> np.ndarray:
    return np.rint(rgb * 255).astype(np.uint8)


class PeakNet(nn.Module):
    """Stub network: one Gaussian bump of Q at input pixel (u, v), constant angle and opening."""

    head = "maps"

    def __init__(self, u: float, v: float, angle: float, opening: float):
        super().__init__()
        self.u, self.v, self.angle, self.opening = u, v, angle, opening
        self.gain = nn.Parameter(torch.ones(()))  # gives the stub a device

    def forward(self, x, rgb_dark=None):
        b, _, h, w = x.shape
        ys = torch.arange(h, dtype=torch.float32).view(h, 1)
        xs = torch.arange(w, dtype=torch.float32).view(1, w)
        q = torch.exp(-((xs - self.u) ** 2 + (ys - self.v) ** 2) / 18.0) * self.gain
        full = lambda value: torch.full((b, 1, h, w), float(value))  # noqa: E731
        return {
            "quality": q.expand(b, 1, h, w),
            "cos": full(math.cos(2 * self.angle)),
            "sin": full(math.sin(2 * self.angle)),
            "opening": full(self.opening / 150.0),
        }


class DepthPeakNet(nn.Module):
    """Stub network whose Q is red minus the normalised depth: input-dependent peaks."""

    head = "maps"

    def __init__(self):
        super().__init__()
        self.gain = nn.Parameter(torch.ones(()))

    def forward(self, x, rgb_dark=None):
        q = (x[:, 1:2] - x[:, :1]) * self.gain
        return {"quality": q, "cos": x[:, 1:2], "sin": x[:, 2:3], "opening": 0.1 + 0 * q}


def stub_detector(net=None, **kwargs) -> GraspDetector:
    settings = {
        "modality": "rgbd",
        "input_size": 64,
        "crop_size": 100,
        "decode": {"min_distance": 5},
    }
    return GraspDetector(net or PeakNet(40, 20, 0.3, 32), **{**settings, **kwargs})


def frame(h: int = 120, w: int = 160, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A random uint8 RGB and a tabletop depth (metres) with a box standing 5 cm out."""
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    depth = np.full((h, w), 0.7, np.float32)
    depth[h // 3 : h // 2, w // 2 : w // 2 + 20] = 0.65
    return rgb, depth


# --- the real checkpoint ------------------------------------------------------------------------


def test_detect_one_frame_in_original_pixels(detector, tiny):
    sample = tiny.samples[0]
    h, w = sample.depth.shape
    det = detector.detect(as_uint8(sample.rgb), sample.depth, top_k=3)
    assert isinstance(det, Detections) and len(det) == 3
    assert det.image_size == (h, w) and det.crop_mode == "image_center"
    assert det.crop_center == ((w - 1) / 2, (h - 1) / 2)
    scores = det.scores()
    assert np.all(scores[:-1] >= scores[1:])  # best first
    rows = det.as_array()
    assert rows.shape == (3, 5) and det.as_tensor().shape == (3, 5)
    # Centres lie inside the image and inside the 100 px crop window around its centre.
    assert np.all((rows[:, 0] >= (w - 1) / 2 - 50) & (rows[:, 0] <= (w - 1) / 2 + 50))
    assert np.all((rows[:, 1] >= (h - 1) / 2 - 50) & (rows[:, 1] <= (h - 1) / 2 + 50))
    assert np.all((rows[:, 2] >= -math.pi / 2) & (rows[:, 2] < math.pi / 2))
    assert np.all(rows[:, 3] >= 1)  # the decoder keeps openings >= 1 px (untrained nets go < 0)
    # Frame and input grasps differ exactly by the crop matrix.
    back = transform_rows(rows, det.matrix)
    np.testing.assert_allclose(back, det.input_grasps, atol=1e-6)
    # ... which is the torch geometry's (vergnet.grasp) too.
    from vergnet.grasp import transform_grasps

    torch_back = transform_grasps(torch.from_numpy(rows), torch.from_numpy(det.matrix))
    np.testing.assert_allclose(torch_back.numpy(), back, atol=1e-9)
    record = json.loads(json.dumps(det.to_dict()))
    assert record["image_size"] == [h, w] and len(record["grasps"]) == 3
    assert record["grasps"][0]["quality"] == pytest.approx(float(scores[0]))
    assert set(detector.last_timing) >= {"preprocess_ms", "network_ms", "decode_ms", "total_ms"}
    assert detector.last_timing["network_ms"] > 0


def test_settings_come_from_the_checkpoint(detector, tiny):
    s = detector.settings()
    assert (s["modality"], s["input_size"], s["crop_size"]) == ("rgbd", 64, 100)
    assert tiny.data["eval_crop"] == "gt_center" and s["crop"] == "image_center"  # label-free
    assert s["decode"]["min_distance"] == 5 and s["decode"]["threshold"] == -1e3  # ckpt + override
    with pytest.raises(ValueError, match="opening_scale"):
        GraspDetector.from_checkpoint(tiny.ckpt, device="cpu", decode={"opening_scale": 100.0})


def test_input_is_evaluations_input(detector, tiny):
    """The network sees what evaluation feeds it for eval_crop=image_center (no darkening)."""
    data = {**tiny.data, "eval_crop": "image_center", "lowlight": {"mode": "none"}}
    dm = GraspDataModule(**data)
    dm.setup("test")
    dataset = dm.dataset("test")
    item = dataset[0]
    sample = load_cornell(dataset.records[0])
    seen = []
    hook = detector.net.register_forward_pre_hook(
        lambda m, args, kw: seen.append(args[0]), with_kwargs=True
    )
    try:
        det = detector.detect(sample.rgb, sample.depth)
    finally:
        hook.remove()
    assert torch.equal(seen[0][0], item["x"])
    np.testing.assert_allclose(det.matrix, item["matrix"].double().numpy(), rtol=1e-6)


def test_holes_are_inpainted_like_the_readers(detector, tiny):
    sample = tiny.samples[1]
    rgb, depth = as_uint8(sample.rgb), sample.depth.copy()
    depth[10:20, 30:50] = 0.0  # a sensor hole
    h, w = depth.shape
    matrix = crop_matrix(((w - 1) / 2, (h - 1) / 2), 100, 64)
    expected = prepare_frame(
        rgb.astype(np.float32) / 255.0, inpaint_depth(depth), matrix, 64, "rgbd"
    )
    got = detector.prepare(rgb, depth)
    assert torch.equal(torch.from_numpy(got["x"]), expected["x"])
    assert torch.equal(torch.from_numpy(got["rgb"]), expected["rgb"])
    assert torch.equal(torch.from_numpy(got["matrix"]), matrix)  # bit for bit


def test_rgb_and_depth_encodings_agree(detector, tiny):
    sample = tiny.samples[0]
    rgb8 = as_uint8(sample.rgb)
    depth_mm = np.rint(sample.depth * 1000).astype(np.uint16)  # what a RealSense delivers
    depth_m = depth_mm.astype(np.float32) / 1000.0
    ref = detector.detect(rgb8, depth_m, return_maps=True)
    variants = [
        detector.detect(rgb8.astype(np.float64) / 255.0, depth_m, return_maps=True),
        detector.detect(torch.from_numpy(rgb8), depth_m, return_maps=True),
        detector.detect(rgb8, depth_mm, depth_unit="mm", return_maps=True),
        detector.detect(rgb8, depth_mm, depth_unit="auto", return_maps=True),
        detector.detect(rgb8, depth_m, depth_unit="auto", return_maps=True),
    ]
    for det in variants:
        assert torch.allclose(det.as_tensor(), ref.as_tensor(), atol=1e-4)
        for key in ("quality", "angle", "opening"):
            np.testing.assert_allclose(det.maps[key], ref.maps[key], atol=1e-5)


def test_batch_equals_frames(detector, tiny):
    frames = [(as_uint8(s.rgb), s.depth) for s in tiny.samples]
    frames[1] = (frames[1][0][5:, 10:], frames[1][1][5:, 10:])  # frames may differ in size
    singles = [detector.detect(r, d, return_maps=True) for r, d in frames]
    batch = detector.detect([r for r, _ in frames], [d for _, d in frames], return_maps=True)
    assert isinstance(batch, list) and len(batch) == 3
    assert detector.last_timing["frames"] == 3
    for one, many in zip(singles, batch):
        assert one.image_size == many.image_size
        assert torch.allclose(one.as_tensor(), many.as_tensor(), atol=1e-4)
        np.testing.assert_allclose(one.maps["quality"], many.maps["quality"], atol=1e-5)
    # An array with a leading batch dimension, and an input-dependent stub with top_k = 3.
    rgb = np.stack([frames[0][0], frames[2][0]])
    depth = np.stack([frames[0][1], frames[2][1]])
    stub = stub_detector(DepthPeakNet(), decode={"min_distance": 5, "threshold": -1e3})
    arrays = stub.detect(rgb, depth, top_k=3)
    for i, det in enumerate(arrays):
        one = stub.detect(rgb[i], depth[i], top_k=3)
        assert len(one) == 3 and torch.allclose(det.as_tensor(), one.as_tensor(), atol=1e-4)
    assert not torch.allclose(arrays[0].as_tensor(), arrays[1].as_tensor())  # Q follows the input


def test_enhancement_head_runs_only_when_asked(detector, tiny):
    sample = tiny.samples[0]
    calls = []
    hook = detector.net.enhance_head.register_forward_hook(lambda *_: calls.append(1))
    try:
        plain = detector.detect(sample.rgb, sample.depth)
        assert calls == [] and plain.enhanced is None
        det = detector.detect(sample.rgb, sample.depth, return_enhanced=True)
        assert calls == [1]
    finally:
        hook.remove()
    assert det.enhanced.shape == (64, 64, 3) and det.enhanced.dtype == np.float32
    assert 0.0 <= det.enhanced.min() and det.enhanced.max() <= 1.0 + 1e-6
    h, w = sample.depth.shape
    assert det.enhanced_frame.shape == (h, w, 3)
    assert np.all(det.enhanced_frame[0, 0] == 0)  # outside the crop window (x 29.5-129.5)
    assert det.enhanced_frame[h // 2, w // 2].sum() > 0
    assert torch.allclose(det.as_tensor(), plain.as_tensor())  # grasps never depend on it
    with pytest.raises(ValueError, match="no enhancement head"):
        stub_detector().detect(sample.rgb, sample.depth, return_enhanced=True)


# --- geometry with a stub network ---------------------------------------------------------------


@pytest.mark.parametrize(
    "crop, crop_size, center",
    [
        (None, 100, (79.5, 59.5)),  # image centre of a 160 x 120 frame
        ((50.0, 70.0), 100, (50.0, 70.0)),  # an explicit centre
        (None, None, (79.5, 59.5)),  # crop_size None: the shorter side, 120 px
    ],
)
def test_grasp_at_known_input_pixel_maps_back(crop, crop_size, center):
    """Q peaks at input (40, 20), angle 0.3, opening 32 px: frame = centre + (p - 31.5) / k."""
    detector = stub_detector(crop_size=crop_size)
    rgb, depth = frame()
    det = detector.detect(rgb, depth, crop=crop)
    k = 64 / (crop_size or 120)
    expected = [center[0] + 8.5 / k, center[1] - 11.5 / k, 0.3, 32 / k, 16 / k]
    assert det.crop_center == center
    assert det.as_tensor()[0].tolist() == pytest.approx(expected, abs=1e-4)
    assert det.input_grasps[0].tolist() == pytest.approx([40, 20, 0.3, 32, 16], abs=1e-4)
    # Q = exp(-r^2 / 18) (sigma 3) smoothed by the decoder's sigma 2: the peak is 9 / 13.
    assert det.best.quality == pytest.approx(9 / 13, abs=0.01)


def test_mask_center_follows_the_mask():
    detector = stub_detector(crop="mask_center")
    rgb, depth = frame()
    mask = np.zeros(depth.shape, bool)
    mask[80:101, 110:131] = True  # centroid (120, 90)
    assert detector.detect(rgb, depth, mask=mask).crop_center == (120.0, 90.0)
    # Without a mask: the box standing out of the table (rows 40-59, columns 80-99).
    assert detector.detect(rgb, depth).crop_center == pytest.approx((89.5, 49.5))


def test_no_peak_gives_no_grasp():
    class Flat(PeakNet):
        def forward(self, x, rgb_dark=None):
            out = super().forward(x)
            return {**out, "quality": torch.zeros_like(out["quality"])}

    det = stub_detector(Flat(0, 0, 0, 10), crop=None).detect(*frame(), top_k=3)
    assert len(det) == 0 and det.best is None and det.as_tensor().shape == (0, 5)
    assert json.loads(json.dumps(det.to_dict()))["grasps"] == []


def test_alexnet_regresses_one_grasp():
    from vergnet.models import AlexNetGrasp

    detector = stub_detector(AlexNetGrasp(4, width=0.01))
    det = detector.detect(*frame(), top_k=3, return_maps=True)
    assert len(det) == 1 and det.best.quality == 1.0 and det.maps is None


# --- bad frames ---------------------------------------------------------------------------------


def _nan_depth():
    depth = frame()[1].copy()
    depth[0, :3] = np.nan
    return depth


@pytest.mark.parametrize(
    "rgb, depth, kwargs, message",
    [
        (frame()[0], frame(100, 160)[1], {}, r"rgb is 120x160 but depth is 100x160"),
        (frame()[0], _nan_depth(), {}, r"3 NaN / inf pixels"),
        (frame()[0], np.zeros((120, 160)), {}, "no valid pixel"),
        (frame()[0][..., 0], frame()[1], {}, "2-D array"),
        (np.zeros((120, 160, 4), np.uint8), frame()[1], {}, "alpha"),
        (np.zeros((3, 120, 160), np.uint8), frame()[1], {}, "channel-first"),
        (frame()[0].astype(np.float32), frame()[1], {}, "divide by 255"),
        (frame()[0].astype(np.uint16), frame()[1], {}, "dtype uint16"),
        (np.zeros((0, 160, 3), np.uint8), frame()[1], {}, "empty"),
        (frame()[0], frame()[1].astype(bool), {}, "dtype bool"),
        (frame()[0], frame()[1], {"depth_unit": "inch"}, "depth_unit must be one of"),
        (frame()[0], frame()[1], {"depth_unit": "mm"}, "depth_unit='m'"),
        (frame()[0], frame()[1] * 1000, {}, "depth_unit='mm'"),
        (frame()[0], frame()[1] * 300, {"depth_unit": "auto"}, "ambiguous.*'cm' or 'mm'"),
        (frame()[0], frame()[1] * 10, {"depth_unit": "auto"}, "fits no unit"),
        (frame()[0], frame()[1] * 1e4, {"depth_unit": "auto"}, "fits no unit"),
        (frame()[0], frame()[1] / 10, {"depth_unit": "auto"}, "fits no unit"),
        (frame()[0], np.repeat(frame()[1][..., None], 3, 2), {}, "3 channels"),
        (frame()[0][:1, :1], frame()[1][:1, :1], {}, "at least 16 px"),
        (frame(49, 200)[0], frame(49, 200)[1], {}, "less than half the checkpoint's 100 px crop"),
        (frame()[0], frame()[1], {"crop": (200.0, 50.0)}, r"crop centre \(200, 50\) lies outside"),
        (frame()[0], frame()[1], {"crop": (-1.0, 50.0)}, "lies outside"),
        (frame()[0], frame()[1], {"crop": "gt_center"}, "ground-truth"),
        (frame()[0], frame()[1], {"top_k": 0}, "top_k"),
        ([frame()[0]] * 2, [frame()[1]], {}, "2 rgb frames but 1 depth"),
        (frame()[0], [frame()[1]], {}, r"rgb is one frame \(120, 160, 3\) but depth is a batch"),
    ],
)
def test_bad_frames_raise(rgb, depth, kwargs, message):
    with pytest.raises(ValueError, match=message):
        stub_detector().detect(rgb, depth, **kwargs)


def test_batch_errors_name_the_frame():
    rgb, depth = frame()
    with pytest.raises(ValueError, match="frame 1 depth has 1 NaN"):
        bad = depth.copy()
        bad[5, 5] = np.nan
        stub_detector().detect([rgb, rgb], [depth, bad])


# --- the predict job ----------------------------------------------------------------------------


def test_predict_cli_writes_json_and_png(tiny, tmp_path):
    from vergnet.data.synthetic import generate_synthetic

    folder = generate_synthetic(
        tmp_path / "cornell", num_images=2, image_size=(96, 128), progress=False, workers=1
    )
    out = tmp_path / "out"
    cli.run(
        "predict.py", f"ckpt_path={tiny.ckpt}", f"input_dir={folder}",
        f"hydra.run.dir={out}", "top_k=2", "decode.threshold=-1000", "device=cpu",
    )  # fmt: skip
    ids = [r.id for r in discover_cornell(folder)]
    assert len(ids) == 2
    for image_id in ids:
        record = json.loads((out / f"{image_id}.json").read_text())
        assert record["image_size"] == [96, 128] and len(record["grasps"]) == 2
        assert record["settings"]["modality"] == "rgbd" and record["settings"]["top_k"] == 2
        assert record["settings"]["crop"] == "image_center"
        png = cv2.imread(str(out / f"{image_id}.png"))
        assert png is not None and png.shape[0] >= 96 and png.shape[1] >= 2 * 128
    assert json.loads((out / "summary.json").read_text())["num_images"] == 2


def test_predict_one_frame_with_png_millimetres(tiny, tmp_path, data_dir):
    sample = tiny.samples[0]
    cv2.imwrite(str(tmp_path / "frame.png"), cv2.cvtColor(as_uint8(sample.rgb), cv2.COLOR_RGB2BGR))
    depth_mm = np.rint(sample.depth * 1000).astype(np.uint16)
    cv2.imwrite(str(tmp_path / "depth.png"), depth_mm)
    np.save(tmp_path / "depth.npy", depth_mm.astype(np.float32) / 1000.0)  # the same metres
    results = []
    for depth in ("depth.png", "depth.npy"):
        out = tmp_path / f"out_{depth.replace('.', '_')}"
        cfg = compose_config(
            "predict",
            [f"ckpt_path={tiny.ckpt}", f"rgb={tmp_path / 'frame.png'}", f"depth={tmp_path / depth}",
             "device=cpu", "decode.threshold=-1000"],
            out, data_dir,
        )  # fmt: skip
        summary = predict(cfg)
        assert summary["num_images"] == 1 and (out / "frame.png").is_file()
        results.append(json.loads((out / "frame.json").read_text()))
    assert (
        results[0]["settings"]["depth_unit"] == "mm" and results[1]["settings"]["depth_unit"] == "m"
    )
    a, b = (r["grasps"][0] for r in results)
    assert [a[k] for k in "xy"] == pytest.approx([b[k] for k in "xy"], abs=1e-4)


def test_predict_jacquard_folder_with_mask_center(tiny, tmp_path, data_dir):
    from vergnet.data.jacquard import discover_jacquard
    from vergnet.data.synthetic import generate_synthetic

    folder = generate_synthetic(
        tmp_path / "jacquard", num_images=1, layout="jacquard", image_size=(128, 128),
        progress=False, workers=1,
    )  # fmt: skip
    (record,) = discover_jacquard(folder)
    cfg = compose_config(
        "predict",
        [f"ckpt_path={tiny.ckpt}", f"input_dir={folder}", "format=jacquard", "crop=mask_center",
         "device=cpu"],
        tmp_path / "out", data_dir,
    )  # fmt: skip
    predict(cfg)
    result = json.loads((tmp_path / "out" / f"{record.id}.json").read_text())
    mask = cv2.imread(str(record.extra["mask"]), cv2.IMREAD_GRAYSCALE) > 0
    ys, xs = np.nonzero(mask)  # the crop is centred on the object mask the folder ships
    assert result["crop_mode"] == "mask_center"
    assert result["crop_center"] == pytest.approx([xs.mean(), ys.mean()], abs=1e-6)


def test_predict_with_the_onnx_backend_gives_the_torch_grasps(tiny, tmp_path, data_dir):
    pytest.importorskip("onnxruntime", reason="onnxruntime not installed (pip install '.[export]')")
    from vergnet.export import export_checkpoint

    ckpt = tmp_path / "model.ckpt"
    ckpt.write_bytes(tiny.ckpt.read_bytes())
    export_checkpoint(ckpt, "onnx", verify=False)  # model.onnx + model.onnx.json beside it
    sample = tiny.samples[2]
    cv2.imwrite(str(tmp_path / "frame.png"), cv2.cvtColor(as_uint8(sample.rgb), cv2.COLOR_RGB2BGR))
    np.save(tmp_path / "depth.npy", sample.depth)
    records = {}
    for backend in ("torch", "onnx"):
        out = tmp_path / backend
        cfg = compose_config(
            "predict",
            [f"ckpt_path={ckpt}", f"rgb={tmp_path / 'frame.png'}", f"depth={tmp_path / 'depth.npy'}",
             f"backend={backend}", "num_threads=1", "top_k=2", "decode.threshold=-1000"],
            out, data_dir,
        )  # fmt: skip
        predict(cfg)
        records[backend] = json.loads((out / "frame.json").read_text())
    t, o = records["torch"], records["onnx"]
    assert (t["settings"]["backend"], o["settings"]["backend"]) == ("torch", "onnx")
    assert o["settings"]["num_threads"] == 1 and o["settings"]["onnx"].endswith("model.onnx")
    assert len(t["grasps"]) == len(o["grasps"]) == 2  # the tiny net's peaks differ by 4e-5
    for a, b in zip(t["grasps"], o["grasps"]):
        assert [a[k] for k in ("x", "y", "angle")] == pytest.approx(
            [b[k] for k in ("x", "y", "angle")], abs=1e-5
        )
        assert [a["opening"], a["jaw"]] == pytest.approx([b["opening"], b["jaw"]], abs=1e-3)
