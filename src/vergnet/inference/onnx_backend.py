"""The detector's ONNX Runtime backend: the exported grasp path and its sidecar, no torch.

``python src/export.py ckpt_path=<ckpt> format=onnx`` writes ``<stem>.onnx`` and
``<stem>.onnx.json`` (``vergnet.export``); the sidecar holds what the detector needs: modality,
input and crop size, crop mode, head, input / output names and the decode settings.
``OnnxBackend`` runs the file with onnxruntime and decodes with ``vergnet.numpy_decode``; the
preprocessing is the detector's own (``vergnet.inference.frames``, numpy and OpenCV). A process using it
never imports torch (tests/test_robot_path.py runs one with ``sys.modules["torch"] = None``).

The export holds the grasp path only: ``return_enhanced`` needs the torch backend.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vergnet.decode_config import DecodeConfig
from vergnet.inference.threads import configure_threads
from vergnet.numpy_decode import decode_grasp_maps, decode_regression

HEAD_OUTPUTS = {"maps": ("quality", "cos", "sin", "opening"), "regression": ("grasp",)}


class ExportError(ValueError):
    """An exported model or sidecar that cannot be used; the message names the file."""

    def __init__(self, path, problem: str):
        self.path, self.problem = str(path), problem
        super().__init__(f"{path}: {problem}")


def onnx_file_for(path: str | Path) -> Path:
    """The ONNX file for ``path``: itself when it ends in ``.onnx``, else the export beside a
    checkpoint (``<dir>/<stem>.onnx``, where ``src/export.py`` writes it by default)."""
    path = Path(path)
    onnx_path = path if path.suffix == ".onnx" else path.with_suffix(".onnx")
    if not onnx_path.is_file():
        hint = "" if path.suffix == ".onnx" else f" (the ONNX export of {path.name})"
        raise ExportError(
            onnx_path,
            f"no such file{hint}: export it first with python src/export.py ckpt_path={path} "
            "format=onnx, or pass the .onnx file",
        )
    return onnx_path


def read_sidecar(onnx_path: str | Path) -> dict:
    """``<file>.onnx.json``, checked for the keys the detector reads."""
    sidecar = Path(f"{onnx_path}.json")
    if not sidecar.is_file():
        raise ExportError(
            sidecar, "no sidecar beside the ONNX file: vergnet.export writes <file>.onnx.json"
        )
    try:
        meta = json.loads(sidecar.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ExportError(sidecar, f"is not valid JSON ({err})") from None
    pre = meta.get("preprocessing") if isinstance(meta, dict) else None
    need = {"format", "head", "input", "outputs", "decode", "preprocessing"}
    missing = sorted(need - set(meta)) if isinstance(meta, dict) else sorted(need)
    if not missing and not {"modality", "input_size", "crop_size", "crop"} <= set(pre or {}):
        missing = ["preprocessing.modality / input_size / crop_size / crop"]
    if missing:
        raise ExportError(sidecar, f"is not a vergnet export sidecar (missing {missing})")
    if meta["format"] != "onnx":
        raise ExportError(sidecar, f"describes a {meta['format']!r} export, not ONNX")
    if meta["head"] not in HEAD_OUTPUTS:
        raise ExportError(sidecar, f"head {meta['head']!r} is none of {sorted(HEAD_OUTPUTS)}")
    names = [o["name"] for o in meta["outputs"]]
    if tuple(names) != HEAD_OUTPUTS[meta["head"]]:
        raise ExportError(
            sidecar,
            f"outputs {names} are not the {meta['head']} head's {HEAD_OUTPUTS[meta['head']]}",
        )
    known = set(DecodeConfig.__dataclass_fields__)
    unknown = sorted(set(meta["decode"]) - known)
    if unknown:
        raise ExportError(
            sidecar, f"decode has key(s) {unknown} this vergnet does not know (a newer export?)"
        )
    return meta


def _providers(device: str) -> list[str]:
    import onnxruntime as ort

    available = ort.get_available_providers()
    device = str(device or "auto")
    if device == "auto":
        return [p for p in ("CUDAExecutionProvider", "CPUExecutionProvider") if p in available]
    if device == "cpu":
        return ["CPUExecutionProvider"]
    if device.startswith("cuda"):
        if "CUDAExecutionProvider" not in available:
            raise ValueError(
                f"device={device!r}: onnxruntime has no CUDA provider here (providers "
                f"{available}; install onnxruntime-gpu, or use device=cpu)"
            )
        return ["CUDAExecutionProvider", "CPUExecutionProvider"]
    raise ValueError(f"device={device!r}: the ONNX backend takes auto, cpu or cuda")


class OnnxBackend:
    """Runs ``onnx_path`` (with its sidecar) on onnxruntime; see the module docstring.

    ``num_threads``: the session's intra-op threads (``vergnet.inference.threads``: default 1 on <= 2
    cores, else min(4, cores // 2)); OpenCV's preprocessing gets the same count.
    """

    name = "onnx"
    is_backend = True
    has_enhancement = False  # the export is the grasp path only
    net = None

    def __init__(self, onnx_path: str | Path, device: str = "auto", num_threads: int | None = None):
        try:
            import onnxruntime as ort
        except ImportError:
            raise ImportError(
                "backend='onnx' needs onnxruntime: pip install onnxruntime (or '.[export]')"
            ) from None
        self.path = Path(onnx_path)
        self.meta = read_sidecar(self.path)
        pre = self.meta["preprocessing"]
        self.head = self.meta["head"]
        self.has_maps = self.head == "maps"
        self.output_names = HEAD_OUTPUTS[self.head]
        self.input_name = self.meta["input"].get("name", "x")
        self.decode_cfg = DecodeConfig(**self.meta["decode"])
        crop = pre["crop"]
        self.settings = {
            "modality": pre["modality"],
            "input_size": int(pre["input_size"]),
            "crop_size": pre["crop_size"],
            "crop": crop if crop is None or isinstance(crop, str) else tuple(crop),
            "opening_scale": self.meta.get("opening_scale", self.decode_cfg.opening_scale),
        }
        self.info = {
            "backend": "onnx",
            "onnx": str(self.path),
            "checkpoint": self.meta.get("checkpoint"),
            "model": self.meta.get("model"),
            "eval_crop": pre.get("checkpoint_eval_crop"),
        }
        self.num_threads = configure_threads(num_threads, torch=False)
        options = ort.SessionOptions()
        options.intra_op_num_threads = self.num_threads
        options.inter_op_num_threads = 1
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        options.log_severity_level = 3  # errors only
        try:
            self.session = ort.InferenceSession(
                str(self.path), sess_options=options, providers=_providers(device)
            )
        except Exception as err:  # onnxruntime raises its own exception types
            first = str(err).splitlines()[0][:200] if str(err) else type(err).__name__
            raise ExportError(self.path, f"onnxruntime cannot load it ({first})") from None
        names = [o.name for o in self.session.get_outputs()]
        if tuple(names) != self.output_names:
            raise ExportError(self.path, f"outputs {names}, its sidecar says {self.output_names}")
        self.device = "cuda" if "CUDA" in self.session.get_providers()[0] else "cpu"

    def run(self, x: np.ndarray, rgb: np.ndarray | None = None) -> dict:
        """The exported outputs for ``x`` (B, C, S, S) float32, by name."""
        if rgb is not None:
            raise ValueError(
                "return_enhanced=True: the ONNX export holds the grasp path only; use "
                "backend='torch'"
            )
        got = self.session.run(None, {self.input_name: np.ascontiguousarray(x, np.float32)})
        return dict(zip(self.output_names, got))

    def decode(
        self, outputs: dict, size: int, config: DecodeConfig, valid: np.ndarray
    ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Outputs -> per image grasp rows (K_i, 5) float32, input px, and scores (K_i,)."""
        if self.head == "regression":
            rows = decode_regression(outputs["grasp"], size, size, config.opening_scale)
            return rows, [np.ones(1, np.float32) for _ in rows]
        maps = [outputs[k] for k in self.output_names]
        return decode_grasp_maps(*maps, config=config, valid=valid)

    def maps(self, outputs: dict, index: int, opening_scale: float) -> dict | None:
        """Image ``index``'s raw maps {"quality", "angle" (rad), "opening" (px)}, or None."""
        if not self.has_maps:
            return None
        o = {k: np.asarray(outputs[k][index, 0], np.float32) for k in self.output_names}
        return {
            "quality": o["quality"],
            "angle": (0.5 * np.arctan2(o["sin"], o["cos"])).astype(np.float32),
            "opening": (o["opening"] * np.float32(opening_scale)).astype(np.float32),
        }

    def enhanced(self, outputs: dict, index: int) -> np.ndarray:
        raise ValueError("the ONNX export has no enhancement head; use backend='torch'")
