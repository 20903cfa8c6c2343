"""The detector's PyTorch backend: a grasp network (or a GraspModule) runs the network inputs.

``TorchBackend`` takes the preprocessed batch ``x`` (B, C, S, S) float32 numpy from
``GraspDetector``, runs the network's grasp path under ``torch.inference_mode`` (the enhancement
head only when asked), and decodes with the network's head (``vergnet.heads``), peaks restricted
to the input pixels that lie in the frame. Results come back as numpy, so the detector treats
both backends alike (``vergnet.inference.onnx_backend`` is the other).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from vergnet.checkpoint import resolve_device
from vergnet.decode_config import DecodeConfig
from vergnet.heads import has_enhancement, head_of
from vergnet.inference.threads import configure_threads


class TorchBackend:
    """``module``: a GraspModule or a bare grasp network (``forward(x, rgb_dark=None) -> dict``);
    ``device``: where it runs (None keeps the module's); ``num_threads``: torch's intra-op threads
    (``vergnet.inference.threads``), set now and again at each call if something changed them."""

    name = "torch"
    is_backend = True

    def __init__(self, module: nn.Module, device=None, num_threads: int | None = None):
        self.module = module
        self.net = getattr(module, "net", module)
        self._head = head_of(self.net)
        self.head = self._head.name
        self.has_maps = self._head.has_maps
        self.has_enhancement = has_enhancement(self.net)
        self.decode_cfg = getattr(module, "decode_cfg", None)
        if device is not None:
            self.module.to(resolve_device(str(device)))
        self.module.eval()
        param = next(self.net.parameters(), None)
        self.device = param.device if param is not None else torch.device("cpu")
        self.num_threads = configure_threads(num_threads, torch=True)

    def _sync(self) -> None:
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)

    def run(self, x: np.ndarray, rgb: np.ndarray | None = None) -> dict:
        """The network's outputs for ``x`` (B, C, S, S); ``rgb`` (B, 3, S, S) also runs the
        enhancement head. Synchronised, so the caller's clock measures the network."""
        if torch.get_num_threads() != self.num_threads:
            torch.set_num_threads(self.num_threads)
        xt = torch.from_numpy(np.ascontiguousarray(x)).to(self.device)
        rgb_t = (
            torch.from_numpy(np.ascontiguousarray(rgb)).to(self.device) if rgb is not None else None
        )
        with torch.inference_mode():
            outputs = self.net(xt, rgb_dark=rgb_t)  # without rgb_dark no enhancement head
        self._sync()
        return outputs

    def decode(
        self, outputs: dict, size: int, config: DecodeConfig, valid: np.ndarray
    ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Outputs -> per image grasp rows (K_i, 5) float32 in input pixels and scores (K_i,),
        peaks only where ``valid`` (B, S, S) bool."""
        with torch.inference_mode():
            mask = torch.from_numpy(valid).to(self.device)
            preds, scores = self._head.decode(outputs, (size, size), config, valid=mask)
        return (
            [p.detach().to("cpu", torch.float32).numpy() for p in preds],
            [s.detach().to("cpu", torch.float32).numpy() for s in scores],
        )

    def maps(self, outputs: dict, index: int, opening_scale: float) -> dict | None:
        """Image ``index``'s maps {"quality", "angle", "opening"} (S, S) float32, or None."""
        maps = self._head.maps(outputs, index, opening_scale)
        return None if maps is None else {k: v.numpy() for k, v in maps.items()}

    def enhanced(self, outputs: dict, index: int) -> np.ndarray:
        """Image ``index``'s enhanced RGB (S, S, 3) float32."""
        return outputs["enhanced"][index].permute(1, 2, 0).float().cpu().numpy()
