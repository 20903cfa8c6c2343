"""Offline low-light copies: a darkened dataset in the source's own format, and reading their manifest.

``make_lowlight_copy`` darkens every RGB image of a dataset (the format's RGB files, see
``vergnet.data.formats``) with ``lowlight.darken_to_levels`` and the per-image seed, and copies every
other file byte for byte. ``lowlight_manifest.json`` records how; ``read_copy_manifest`` finds it,
so that a copy is never darkened a second time by mistake (``GraspDataModule`` refuses that unless
asked). The copy is built in an owner-named scratch folder (``vergnet.data.scratch``) and renamed
into place when complete; the scratch folders of killed runs are removed by the next run.
"""

from __future__ import annotations

import importlib.metadata
import json
import logging
import os
import re
import shutil
from collections.abc import Mapping
from datetime import datetime, timezone
from pathlib import Path

import cv2
import numpy as np
import torch
from tqdm import tqdm

from vergnet.data.formats import get_format
from vergnet.data.lowlight import LowLightConfig, darken_to_levels
from vergnet.data.sample import DataError
from vergnet.data.scratch import build_dir, remove_stale, set_aside

log = logging.getLogger(__name__)

MANIFEST_NAME = "lowlight_manifest.json"
MANIFEST_KIND = "vergnet-lowlight-copy"


def seed_rule(rgb_suffix: str) -> str:
    """How the copy's per-image seeds are made (recorded in its manifest)."""
    return (
        "seed = sample_seed(lowlight.seed, image_id): the first 8 bytes (big-endian) of "
        "sha256(f'{lowlight.seed}:{image_id}'), masked to 63 bits, seeds a CPU torch.Generator; "
        f"image_id = the RGB file name without {rgb_suffix!r}"
    )


def read_copy_manifest(root: str | Path) -> dict | None:
    """The ``lowlight_manifest.json`` of a low-light copy at ``root``, or None when there is none.

    Raises ``DataError`` naming the file when it is not a readable copy manifest.
    """
    path = Path(root) / MANIFEST_NAME
    if not path.is_file():
        return None
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise DataError(path, f"not a readable low-light manifest: {error}") from None
    if not isinstance(manifest, dict) or manifest.get("kind") != MANIFEST_KIND:
        raise DataError(path, f"not a low-light copy manifest (kind != {MANIFEST_KIND!r})")
    try:
        LowLightConfig.from_mapping(manifest.get("lowlight"))
    except (TypeError, ValueError) as error:
        raise DataError(path, f"bad 'lowlight' entry: {error}") from None
    return manifest


def _darken_png(src: Path, dst: Path, cfg: LowLightConfig, seed: int) -> None:
    """Read an 8/16-bit colour PNG, darken it in float RGB, round back to its depth, write a PNG."""
    raw = cv2.imread(str(src), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise DataError(src, "cannot be read as an image")
    if raw.ndim != 3 or raw.shape[2] != 3:
        raise DataError(src, f"expected a 3-channel colour image, got shape {raw.shape}")
    if raw.dtype not in (np.uint8, np.uint16):
        raise DataError(src, f"expected an 8- or 16-bit image, got dtype {raw.dtype}")
    full_scale = int(np.iinfo(raw.dtype).max)
    rgb = raw[:, :, ::-1].astype(np.float32) / full_scale  # cv2 reads BGR
    encoded = darken_to_levels(rgb, cfg, seed, full_scale)[:, :, ::-1]
    if not cv2.imwrite(str(dst), np.ascontiguousarray(encoded)):
        raise OSError(f"{dst}: cv2.imwrite failed")


def _versions() -> dict:
    try:
        vergnet_version = importlib.metadata.version("vergnet")
    except importlib.metadata.PackageNotFoundError:
        vergnet_version = "unknown"
    return {
        "vergnet": vergnet_version,
        "torch": torch.__version__,
        "numpy": np.__version__,
        "opencv": cv2.__version__,
    }


def make_lowlight_copy(
    src: str | Path,
    out: str | Path,
    fmt: str,
    lowlight_cfg: LowLightConfig | Mapping,
    overwrite: bool = False,
    progress: bool = True,
) -> dict:
    """Write a low-light copy of the dataset under ``src`` to ``out``, in the same format.

    Every RGB file of format ``fmt`` is darkened with ``lowlight_cfg`` and the per-image seed
    ``seed_for(image id)``, then rounded back to the PNG's bit depth (``darken_to_levels``); every
    other file (depth, grasps, masks, point clouds, object_ids.csv, ...) is copied byte for byte (a
    real copy, not a link). ``out/lowlight_manifest.json`` records the parameters, the seed rule,
    counts and versions. The copy is built in a scratch folder beside ``out`` and renamed to
    ``out`` only when complete, so an interrupted run leaves no ``out``; scratch folders left by
    killed runs are removed (and logged) first. An existing ``out`` is an error unless
    ``overwrite``; it is replaced only after the new copy is complete. Returns the manifest dict.
    """
    cfg = LowLightConfig.from_mapping(lowlight_cfg)
    if cfg.mode == "none":
        raise ValueError(
            "lowlight.mode is 'none': a low-light copy needs mode 'gamma' or 'physical'"
        )
    layout = get_format(fmt)
    src, out = Path(src).resolve(), Path(out).resolve()
    if not src.is_dir():
        raise FileNotFoundError(f"data.root {src}: not a directory")
    if out == src or src in out.parents or out in src.parents:
        raise ValueError(f"out {out} and data.root {src} must not contain each other")
    if (src / MANIFEST_NAME).exists():
        raise ValueError(
            f"data.root {src} is already a low-light copy ({MANIFEST_NAME}); use the original"
        )
    if out.exists() and not overwrite:
        raise FileExistsError(f"out {out} already exists (pass overwrite=true to replace it)")
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"out {out} exists and is not a directory")

    files = sorted(p for p in src.rglob("*") if p.is_file())
    rgb_files = [p for p in files if layout.is_rgb(p.name)]
    if not rgb_files:
        raise ValueError(
            f"data.root {src}: no {fmt} RGB images (*{layout.rgb_suffix}); is data.format right?"
        )
    ids = [layout.image_id(p) for p in rgb_files]
    if len(set(ids)) != len(ids):
        raise ValueError(
            f"data.root {src}: two RGB files share an image id, their noise would repeat"
        )

    out.parent.mkdir(parents=True, exist_ok=True)
    legacy = re.compile(rf"^{re.escape(out.name)}\.tmp-[0-9a-f]{{8}}$")  # older versions' scratch
    remove_stale(out.parent, "low-light copy", legacy=legacy)
    aside = None
    try:
        with build_dir(out) as tmp:
            n_dark = n_copied = 0
            for path in tqdm(files, desc=f"low-light {fmt}", unit="file", disable=not progress):
                dst = tmp / path.relative_to(src)
                dst.parent.mkdir(parents=True, exist_ok=True)
                if layout.is_rgb(path.name):
                    _darken_png(path, dst, cfg, cfg.seed_for(layout.image_id(path)))
                    n_dark += 1
                else:
                    shutil.copy2(path, dst)
                    n_copied += 1
            manifest = {
                "kind": MANIFEST_KIND,
                "manifest_version": 1,
                "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "source_root": str(src),
                "out": str(out),
                "format": fmt,
                "lowlight": cfg.to_dict(),
                "seed_rule": seed_rule(layout.rgb_suffix),
                "rgb_rule": f"*{layout.rgb_suffix} darkened in float RGB, rounded to the PNG's "
                "bit depth",
                "counts": {"rgb_darkened": n_dark, "copied": n_copied, "files": n_dark + n_copied},
                "versions": _versions(),
            }
            (tmp / MANIFEST_NAME).write_text(json.dumps(manifest, indent=2) + "\n")
            if out.exists():
                if not overwrite:  # appeared while we worked: never rename over someone's data
                    raise FileExistsError(f"out {out} appeared while the copy was being written")
                aside = set_aside(out)
    except BaseException:  # KeyboardInterrupt too: build_dir removed the scratch folder
        if aside is not None and not out.exists():
            os.replace(aside, out)
        raise
    if aside is not None:
        shutil.rmtree(aside, ignore_errors=True)
    return manifest


# -----------------------------------------------------------------------------
# The condition a dataset is really in


def _short(cfg: dict) -> str:
    if cfg.get("mode") == "gamma":
        return f"gamma {cfg['gamma']}, noise_std {cfg['noise_std']}"
    if cfg.get("mode") == "physical":
        return f"physical, light_level {cfg['light_level']}"
    return "none"


def effective_lowlight(root: Path, online: LowLightConfig, darken_dark_copy: bool) -> dict:
    """The low-light condition of the images read from ``root`` once ``online`` is applied.

    A dict with the ``LowLightConfig`` keys of the condition and ``applied``: "none", "online",
    "offline copy <root>" (a ``make_lowlight_copy`` folder read as it is) or "offline copy <root>
    + online" (darkened twice, only with ``darken_dark_copy``; ``stages`` lists both, and for two
    gamma stages ``gamma`` is their product, the curve's exponent). Raises ``ValueError`` naming
    the manifest when a darkening config meets an already dark copy without ``darken_dark_copy``.
    """
    manifest = read_copy_manifest(root)
    if manifest is None:
        return {**online.to_dict(), "applied": "none" if online.mode == "none" else "online"}
    offline = LowLightConfig.from_mapping(manifest["lowlight"]).to_dict()
    copy = {"copy_of": manifest.get("source_root"), "manifest": str(root / MANIFEST_NAME)}
    if online.mode == "none":
        return {**offline, "applied": f"offline copy {root}", **copy}
    if not darken_dark_copy:
        raise ValueError(
            f"{root / MANIFEST_NAME}: data.root is already a low-light copy ({_short(offline)}) "
            f"and the lowlight config would darken it again ({_short(online.to_dict())}): pass "
            "lowlight=none to use the copy as it is, or data.darken_dark_copy=true to darken it "
            "twice on purpose"
        )
    stacked = {
        "applied": f"offline copy {root} + online",
        "mode": offline["mode"] if offline["mode"] == online.mode else "mixed",
        "stages": [offline, online.to_dict()],
        **copy,
    }
    if offline["mode"] == online.mode == "gamma":
        stacked["gamma"] = offline["gamma"] * online.gamma
    return stacked
