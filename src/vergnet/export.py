"""Export a checkpoint's grasp path to TorchScript or ONNX, with a JSON sidecar for the robot side.

Only the grasp path is exported: ``GraspPath`` copies the network without its enhancement head
(VERGNet's B_FE only feeds training losses, GUIDE §1), and its ``forward(x)`` returns a tuple:
``(quality, cos, sin, opening)``, each ``Tensor[B, 1, S, S]``, for the map models, or ``(grasp,)``,
``Tensor[B, 6]``, for AlexNet. The batch axis is dynamic; the spatial size is the checkpoint's
``input_size`` (preprocessing always produces it).

- TorchScript: ``torch.jit.trace`` of the wrapper (``torch.jit.load(path)`` runs it, no vergnet).
- ONNX: ``torch.onnx.export``; by default the TorchScript-based exporter (``dynamo=False``: fast,
  opset >= 17; torch calls it deprecated), falling back to the ``torch.export``-based one
  (``dynamo=True``, opset >= 18) where it fails (AlexNet's adaptive pool).

The sidecar ``<file>.json`` holds what a robot without this package needs to reproduce the
pipeline: input layout and channel order, the crop (centre rule, crop size, the affine matrix
formula, warp flags), the normalisation, the output names and shapes, and how maps become grasps
(``opening_scale``, the decode configuration). Both are checked against eager PyTorch after export
(``verify``: max absolute difference at batch 1 and 3), and the result goes into the sidecar.

``GraspDetector.from_checkpoint("<file>.onnx")`` (``backend="onnx"``, ``vergnet.inference.onnx_backend``)
runs an ONNX export with its sidecar on onnxruntime, without torch, and gives the torch backend's
grasps.
"""

from __future__ import annotations

import copy
import json
import logging
import warnings
from pathlib import Path

import torch
from torch import Tensor, nn

from vergnet.heads import enhancement_modules, head_of
from vergnet.imaging import MASK_MIN_PIXELS
from vergnet.models import count_parameters

log = logging.getLogger(__name__)

FORMATS = ("onnx", "torchscript")
SUFFIXES = {"onnx": ".onnx", "torchscript": ".torchscript.pt"}
INPUT_NAME = "x"
CHANNELS = {"depth": ["depth"], "rgb": ["r", "g", "b"], "rgbd": ["depth", "r", "g", "b"]}


class GraspPath(nn.Module):
    """The grasp path of a network: ``forward(x: Tensor[B, C, S, S]) -> tuple of outputs``.

    A deep copy of ``net`` (a grasp network or a ``GraspModule``) in eval mode, without the
    submodules named in ``net.enhancement_modules`` (default ``ENHANCEMENT_MODULES``): its
    parameters are the grasp path's only. ``output_names``: ("quality", "cos", "sin", "opening")
    or ("grasp",).
    """

    def __init__(self, net: nn.Module):
        super().__init__()
        net = copy.deepcopy(getattr(net, "net", net)).eval()
        for name in enhancement_modules(net):
            if not isinstance(getattr(net, name, None), nn.Module):
                raise ValueError(
                    f"{type(net).__name__} declares the enhancement submodule {name!r}, "
                    "which it does not have"
                )
            setattr(net, name, None)  # forward(x) without rgb_dark never touches it
        self.net = net
        self.head = head_of(net)
        self.output_names = self.head.output_names
        self.in_channels = getattr(net, "in_channels", None)

    def forward(self, x: Tensor) -> tuple[Tensor, ...]:
        out = self.net(x)
        return tuple(out[k] for k in self.output_names)


def export_torchscript(wrapper: GraspPath, example: Tensor, path: str | Path) -> Path:
    """Trace ``wrapper`` on ``example`` (Tensor[B, C, S, S]) and save it to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with torch.no_grad(), warnings.catch_warnings():
        # The models' input checks read shapes as Python numbers; S is fixed, so that is exact.
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        # check_trace re-traces to compare; verify_export compares with eager PyTorch instead.
        traced = torch.jit.trace(wrapper.eval(), (example,), check_trace=False)
    traced.save(str(path))
    return path


def export_onnx(
    wrapper: GraspPath, example: Tensor, path: str | Path, opset: int = 17, dynamo: bool = False
) -> tuple[Path, str]:
    """Export ``wrapper`` to ONNX at ``path`` with a dynamic batch axis named "batch".

    ``dynamo=False`` tries the TorchScript-based exporter first and falls back to the
    ``torch.export``-based one (opset >= 18) where it fails: it cannot export AlexNet's adaptive
    average pool with a dynamic batch ("input size not accessible"). Returns (path, exporter used).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if opset < 17:
        raise ValueError(f"opset must be >= 17, got {opset}")
    names = list(wrapper.output_names)
    common = dict(input_names=[INPUT_NAME], output_names=names, verbose=False)
    wrapper = wrapper.eval()
    if not dynamo:
        axes = {name: {0: "batch"} for name in [INPUT_NAME, *names]}
        try:
            with torch.no_grad(), warnings.catch_warnings():
                warnings.simplefilter("ignore")  # TracerWarning (fixed S), legacy-exporter notice
                torch.onnx.export(
                    wrapper, (example,), str(path), dynamo=False, dynamic_axes=axes,
                    opset_version=int(opset), do_constant_folding=True, **common,
                )  # fmt: skip
            return path, f"torch.onnx.export TorchScript-based (dynamo=False), opset {opset}"
        except Exception as error:  # the legacy exporter raises several types
            reason = str(error).splitlines()[0][:200]
            log.warning(
                f"TorchScript-based ONNX export failed ({reason}); retrying with dynamo=True"
            )
    opset = max(int(opset), 18)  # the torch.export-based exporter implements opset 18 and up
    batch = torch.export.Dim("batch", min=1, max=4096)
    with torch.no_grad():
        torch.onnx.export(
            wrapper, (example,), str(path), dynamo=True, external_data=False,
            dynamic_shapes={INPUT_NAME: {0: batch}}, opset_version=opset, **common,
        )  # fmt: skip
    return path, f"torch.onnx.export torch.export-based (dynamo=True), opset {opset}"


def verify_export(
    path: str | Path, fmt: str, wrapper: GraspPath, shape: tuple[int, int, int], batches=(1, 3)
) -> dict:
    """Max absolute difference between the exported model and eager ``wrapper`` on random inputs
    of ``(batch, *shape)`` for each batch size -> {"batch_1": float, ...} (or {"skipped": why})."""
    if fmt == "torchscript":
        loaded = torch.jit.load(str(path))

        def run(x):
            with torch.no_grad():
                return [t.numpy() for t in loaded(x)]
    else:
        try:
            import onnxruntime as ort
        except ImportError:
            return {"skipped": "onnxruntime is not installed (pip install '.[export]')"}
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])

        def run(x):
            return session.run(None, {INPUT_NAME: x.numpy()})

    generator = torch.Generator().manual_seed(0)
    result = {}
    for b in batches:
        x = torch.randn(b, *shape, generator=generator)
        with torch.no_grad():
            reference = wrapper(x)
        got = run(x)
        if len(got) != len(reference):
            raise RuntimeError(f"{path}: {len(got)} outputs, eager has {len(reference)}")
        result[f"batch_{b}"] = max(
            float((torch.from_numpy(g) - r).abs().max()) for g, r in zip(got, reference)
        )
    return result


def _preprocessing(settings: dict, channels: list[str]) -> dict:
    """The crop and normalisation, stated so that another implementation can reproduce them."""
    return {
        "modality": settings["modality"],
        "input_size": settings["input_size"],
        "crop_size": settings["crop_size"],
        "crop": settings["crop"],
        "checkpoint_eval_crop": settings.get("eval_crop"),
        "channels": channels,
        "layout": "NCHW float32",
        "frame_inputs": "rgb (H, W, 3) R, G, B float in [0, 1]; depth (H, W) float metres",
        "crop_size_note": "frame pixels; null means the frame's shorter side",
        "crop_center": {
            "image_center": "cx = (W - 1) / 2, cy = (H - 1) / 2",
            "mask_center": "centroid of the object mask, or of the pixels >= 8 mm closer than a "
            "least-squares plane fitted to the depth (vergnet.imaging.foreground_from_depth); "
            f"the image centre when fewer than {MASK_MIN_PIXELS} pixels qualify",
        },
        "matrix": "M = [[k, 0, (S - 1) / 2 - k * cx], [0, k, (S - 1) / 2 - k * cy]], k = S / "
        "crop_size, S = input_size: frame pixel (x, y, 1) -> input pixel",
        "warp": "cv2.warpAffine(image, M, (S, S), flags=cv2.INTER_LINEAR, "
        "borderMode=cv2.BORDER_REFLECT_101) on float32 images",
        "depth": "holes (<= 0) inpainted first (cv2.inpaint Navier-Stokes, radius 1, on depth / "
        "max valid depth); warped; minus its mean; clipped to [-1, 1]",
        "rgb": "warped; clipped to [0, 1]; minus its mean (one scalar over all three channels); "
        "channel-first",
        "lowlight": "none at inference: frames are used as the camera delivers them",
        "valid_pixels": "input pixels whose frame position (inverse of M) lies in [0, W - 1] x "
        "[0, H - 1]; peaks are picked only there, so every grasp centre lies in the frame",
        "frame_checks": "refused: a side under 16 px or under half of crop_size, a crop centre "
        "outside the frame, NaN / inf depth, multi-channel depth (vergnet.inference.frames)",
    }


def export_checkpoint(
    ckpt_path: str | Path,
    format: str = "onnx",
    out: str | Path | None = None,
    opset: int = 17,
    dynamo: bool = False,
    verify: bool = True,
    crop=None,
    decode: dict | None = None,
) -> dict:
    """Export ``ckpt_path``'s grasp path; returns the sidecar (also written to ``<file>.json``).

    ``out``: the output file (default: next to the checkpoint, ``<stem>.onnx`` or
    ``<stem>.torchscript.pt``). ``crop`` / ``decode``: as ``GraspDetector.from_checkpoint``; they
    are only recorded (the exported graph stops at the maps).
    """
    from vergnet.inference import GraspDetector

    if format not in FORMATS:
        raise ValueError(f"format must be one of {FORMATS}, got {format!r}")
    ckpt_path = Path(ckpt_path)
    detector = GraspDetector.from_checkpoint(ckpt_path, device="cpu", decode=decode, crop=crop)
    settings = detector.settings()
    wrapper = GraspPath(detector.net)
    channels = CHANNELS[detector.modality]
    s = detector.input_size
    shape = (len(channels), s, s)
    path = Path(out) if out else ckpt_path.parent / f"{ckpt_path.stem}{SUFFIXES[format]}"
    example = torch.randn(2, *shape, generator=torch.Generator().manual_seed(0))
    if format == "torchscript":
        export_torchscript(wrapper, example, path)
        exporter = f"torch.jit.trace (torch {torch.__version__})"
    else:
        _, exporter = export_onnx(wrapper, example, path, opset=opset, dynamo=dynamo)
        exporter = f"{exporter} (torch {torch.__version__})"
    shapes = wrapper.head.output_shapes(s)
    outputs = [{"name": n, "shape": shapes[n]} for n in wrapper.output_names]
    sidecar = {
        "format": format,
        "file": path.name,
        "exporter": exporter,
        "checkpoint": str(ckpt_path),
        "model": settings.get("model"),
        "head": wrapper.head.name,
        "grasp_path_only": True,
        "num_parameters": count_parameters(wrapper),
        "num_parameters_with_enhancement": count_parameters(detector.net),
        "input": {"name": INPUT_NAME, "shape": ["batch", *shape], "dtype": "float32"},
        "outputs": outputs,
        "preprocessing": _preprocessing(settings, channels),
        "opening_scale": settings["decode"]["opening_scale"],
        "decode": settings["decode"],
        "postprocessing": wrapper.head.postprocessing(settings["decode"]),
    }
    if verify:
        sidecar["verification_max_abs_error"] = verify_export(path, format, wrapper, shape)
    sidecar_path = Path(f"{path}.json")
    sidecar_path.write_text(json.dumps(sidecar, indent=2))
    log.info(f"{format}: {path} (+ {sidecar_path.name}); {sidecar['num_parameters']:,} parameters")
    return {**sidecar, "path": str(path), "sidecar": str(sidecar_path)}


def export(cfg) -> dict:
    """The export job (conf/export.yaml)."""
    from omegaconf import OmegaConf

    if not cfg.get("ckpt_path"):
        raise ValueError(
            "ckpt_path is missing: python src/export.py ckpt_path=<run>/checkpoints/last.ckpt"
        )
    decode = cfg.get("decode")
    crop = cfg.get("crop")
    return export_checkpoint(
        cfg.ckpt_path,
        format=cfg.get("format", "onnx"),
        out=cfg.get("out"),
        opset=int(cfg.get("opset", 17)),
        dynamo=bool(cfg.get("dynamo", False)),
        verify=bool(cfg.get("verify", True)),
        crop=crop if crop is None or isinstance(crop, str) else tuple(crop),
        decode=OmegaConf.to_container(decode, resolve=True) if decode is not None else None,
    )
