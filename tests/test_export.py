"""Export of the grasp path: TorchScript and ONNX match eager PyTorch, no enhancement head."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from conftest import TINY, compose_config
from vergnet.checkpoint import load_checkpoint
from vergnet.export import GraspPath, export, export_checkpoint, export_onnx, export_torchscript
from vergnet.grasp_maps import MAP_KEYS
from vergnet.models import AlexNetGrasp, GRConvNet, count_parameters
from vergnet.training import train


def onnx_modules():
    """(onnx, onnxruntime), or skip: they come with the `export` extra."""
    why = "onnx / onnxruntime not installed (pip install -e '.[export]')"
    return pytest.importorskip("onnx", reason=why), pytest.importorskip("onnxruntime", reason=why)


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory, data_dir) -> Path:
    """One tiny VERGNet checkpoint (width 0.25, input 64, 2 training steps)."""
    out = tmp_path_factory.mktemp("train")
    cfg = compose_config("train", [*TINY, "trainer.max_epochs=1", "test=false"], out, data_dir)
    train(cfg)
    return Path(json.loads((out / "train_summary.json").read_text())["last_checkpoint"])


@pytest.fixture(scope="module")
def eager(ckpt):
    return load_checkpoint(ckpt).net.eval()


def inputs(batch: int, channels: int = 4, size: int = 64, seed: int = 1) -> torch.Tensor:
    return torch.randn(batch, channels, size, size, generator=torch.Generator().manual_seed(seed))


def reference(net, x) -> list[np.ndarray]:
    with torch.no_grad():
        out = net(x)
    return [out[k].numpy() for k in MAP_KEYS]


def test_grasp_path_drops_the_enhancement_head(eager):
    wrapper = GraspPath(eager)
    expected = count_parameters(eager) - count_parameters(eager.enhance_head)
    assert count_parameters(wrapper) == expected < count_parameters(eager)
    assert eager.enhance_head is not None  # the original is untouched (a copy was stripped)
    x = inputs(2)
    for got, ref in zip(wrapper(x), reference(eager, x)):
        np.testing.assert_allclose(got.detach().numpy(), ref, atol=1e-6)
    plain = GRConvNet(4, 8)
    assert count_parameters(GraspPath(plain)) == count_parameters(plain)  # nothing to drop


def test_enhancement_branch_without_known_submodule_is_an_error():
    class Odd(nn.Module):
        head = "maps"
        enhancement_modules = ("enhance_head",)

    with pytest.raises(ValueError, match="enhance_head"):
        GraspPath(Odd())


def test_torchscript_matches_eager(ckpt, eager, tmp_path, data_dir):
    out = tmp_path / "model.torchscript.pt"
    cfg = compose_config(
        "export", [f"ckpt_path={ckpt}", "format=torchscript", f"out={out}"], tmp_path, data_dir
    )
    result = export(cfg)
    assert Path(result["path"]) == out and out.is_file()
    loaded = torch.jit.load(str(out))
    for batch in (1, 3):
        x = inputs(batch)
        with torch.no_grad():
            got = loaded(x)
        assert len(got) == 4
        for g, r in zip(got, reference(eager, x)):
            assert g.shape == (batch, 1, 64, 64)
            np.testing.assert_allclose(g.numpy(), r, atol=1e-4)
    sidecar = json.loads(Path(f"{out}.json").read_text())
    assert sidecar["format"] == "torchscript" and sidecar["file"] == out.name
    assert max(sidecar["verification_max_abs_error"].values()) < 1e-4


def test_onnx_matches_eager_with_dynamic_batch(ckpt, eager):
    onnx, ort = onnx_modules()
    result = export_checkpoint(ckpt, format="onnx")  # default: next to the checkpoint
    path = Path(result["path"])
    assert path == ckpt.parent / f"{ckpt.stem}.onnx" and path.is_file()
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    assert [o.name for o in session.get_outputs()] == list(MAP_KEYS)  # 4 outputs only
    for batch in (1, 3):
        x = inputs(batch)
        got = session.run(None, {"x": x.numpy()})
        for g, r in zip(got, reference(eager, x)):
            assert g.shape == (batch, 1, 64, 64)
            np.testing.assert_allclose(g, r, atol=1e-4)
    graph = onnx.load(str(path)).graph
    assert graph.input[0].type.tensor_type.shape.dim[0].dim_param == "batch"
    ops = [node.op_type for node in graph.node]
    # The grasp head has 2 transposed convs; the enhancement head would add 2 more and a tanh.
    assert ops.count("ConvTranspose") == 2 and "Tanh" not in ops

    sidecar = json.loads(Path(result["sidecar"]).read_text())
    assert sidecar["num_parameters"] == count_parameters(eager) - count_parameters(
        eager.enhance_head
    )
    pre = sidecar["preprocessing"]
    assert (pre["modality"], pre["input_size"], pre["crop_size"]) == ("rgbd", 64, 100)
    assert pre["crop"] == "image_center" and pre["channels"] == ["depth", "r", "g", "b"]
    assert sidecar["input"]["shape"] == ["batch", 4, 64, 64]
    assert sidecar["opening_scale"] == 150.0 and sidecar["decode"]["min_distance"] == 5
    assert [o["name"] for o in sidecar["outputs"]] == list(MAP_KEYS)


def test_alexnet_exports_its_six_vector(tmp_path):
    _, ort = onnx_modules()
    net = AlexNetGrasp(4, width=0.01).eval()
    wrapper = GraspPath(net)
    assert wrapper.output_names == ("grasp",)
    example = inputs(2)
    export_torchscript(wrapper, example, tmp_path / "alex.pt")
    path, exporter = export_onnx(wrapper, example, tmp_path / "alex.onnx")
    loaded = torch.jit.load(str(tmp_path / "alex.pt"))
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    for batch in (1, 3):
        x = inputs(batch, seed=batch)
        with torch.no_grad():
            ref = net(x)["grasp"].numpy()
            script = loaded(x)[0].numpy()
        (onnx_out,) = session.run(None, {"x": x.numpy()})
        assert ref.shape == script.shape == onnx_out.shape == (batch, 6)
        np.testing.assert_allclose(script, ref, atol=1e-4)
        np.testing.assert_allclose(onnx_out, ref, atol=1e-4)
    assert "opset" in exporter


def test_bad_format_is_an_error(ckpt):
    with pytest.raises(ValueError, match="format"):
        export_checkpoint(ckpt, format="tflite")
