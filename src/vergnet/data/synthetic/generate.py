"""Synthetic datasets: parameters, objects and images, written in a format by worker processes, cached.

``generate_synthetic`` writes a dataset into a folder in the registered format ``layout``
(``vergnet.data.formats``: the format's own writer, the same files its reader reads);
``ensure_synthetic`` keeps one per parameter set under ``<root>/<layout>-<hash>/``, generated on
first use. Every image is drawn from ``numpy.random.default_rng`` streams keyed by (seed, what,
index), so the same parameters give byte-identical files whatever the number of worker processes.
``manifest.json``, written last, lists the parameters, counts and objects.
"""

from __future__ import annotations

import argparse
import hashlib
import inspect
import json
import logging
import math
import multiprocessing
import os
import re
import shutil
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from tqdm import tqdm

from vergnet.data.formats import FrameToWrite, format_names, get_format
from vergnet.data.scratch import cached_build
from vergnet.data.synthetic.grasps import sample_grasps
from vergnet.data.synthetic.objects import ObjectSpec, sample_object
from vergnet.data.synthetic.render import Pose, render_object
from vergnet.data.synthetic.scene import STYLES, LayoutStyle, Scene, make_scene

log = logging.getLogger(__name__)

GENERATOR_VERSION = 3  # bump when the output changes: it is part of the cache key
LAYOUTS = format_names()  # every registered format can be generated
MANIFEST = "manifest.json"
ID_MAP = "object_ids.csv"  # Cornell's id map (written by the format's write_index)
IMAGES_PER_OBJECT = 885 / 240  # Cornell's ratio, for the default number of objects
# Scratch folders of the version before owner-named ones: .<layout>-<key>.<8 random characters>
LEGACY_SCRATCH = re.compile(r"^\.[a-z0-9_]+-[0-9a-f]{10}\.[a-z0-9_]{8}$")


def _resolve_params(
    num_images: int = 300,
    num_objects: int | None = None,
    seed: int = 0,
    layout: str = "cornell",
    image_size: tuple[int, int] | None = None,
    thin_fraction: float = 0.25,
) -> dict:
    """Validate the generator's parameters and fill in the defaults that depend on others."""
    if layout not in format_names():
        raise ValueError(f"layout must be one of {format_names()}, got {layout!r}")
    if int(num_images) != num_images or num_images < 1:
        raise ValueError(f"num_images must be a positive integer, got {num_images!r}")
    if num_objects is None:
        num_objects = max(1, round(num_images / IMAGES_PER_OBJECT))
    if int(num_objects) != num_objects or not 1 <= num_objects <= num_images:
        raise ValueError(
            f"num_objects must be an integer in [1, num_images={num_images}], got {num_objects!r}"
        )
    size = (
        get_format(layout).default_image_size
        if image_size is None
        else tuple(int(v) for v in image_size)
    )
    if len(size) != 2 or min(size) < 96:
        raise ValueError(
            f"image_size must be (height, width) with both >= 96 px, got {image_size!r}"
        )
    if not 0.0 <= thin_fraction <= 1.0:
        raise ValueError(f"thin_fraction must be in [0, 1], got {thin_fraction!r}")
    return {
        "num_images": int(num_images),
        "num_objects": int(num_objects),
        "seed": int(seed),
        "layout": layout,
        "image_size": [size[0], size[1]],
        "thin_fraction": float(thin_fraction),
    }


def object_specs(
    num_objects: int,
    seed: int,
    thin_fraction: float,
    image_size: tuple[int, int],
    style: LayoutStyle | None = None,
) -> list[ObjectSpec]:
    """The dataset's objects: exactly ``round(thin_fraction * num_objects)`` thin ones, each checked
    to offer at least 2 grasps lying flat in the middle of the image (else redrawn)."""
    h, w = image_size
    s = min(h, w) / 480 * (style or STYLES["cornell"]).zoom
    n_thin = round(thin_fraction * num_objects)
    thin = np.random.default_rng([seed, 2]).permutation(num_objects) < n_thin
    specs = []
    for i in range(num_objects):
        rng = np.random.default_rng([seed, 0, i])
        for _ in range(20):
            spec = sample_object(rng, i, bool(thin[i]), s)
            obj = render_object(
                spec, Pose(w / 2, h / 2, float(rng.uniform(0, math.pi)), 1.0), (h, w), 0
            )
            mask = np.zeros((h, w), dtype=bool)
            mask[obj.rows, obj.cols] = obj.sdf < 0
            if len(sample_grasps(mask, rng, s)[0]) >= 2 and spec.radius < min(h, w) / 2 - 16 * s:
                break
        specs.append(spec)
    return specs


def style_of(layout: str) -> LayoutStyle:
    """The scene style of a layout (Cornell's for a layout without its own)."""
    return STYLES.get(layout, STYLES["cornell"])


def image_objects(num_images: int, num_objects: int) -> list[int]:
    """Object index of every image: contiguous runs of equal length (+-1), like Cornell's ids."""
    return [i * num_objects // num_images for i in range(num_images)]


@dataclass
class _Plan:
    """Everything needed to make image ``i`` of a dataset, alone (so that workers can)."""

    params: dict
    specs: list[ObjectSpec]
    owners: list[int]  # object index of every image

    @classmethod
    def build(cls, params: dict) -> _Plan:
        size = tuple(params["image_size"])
        style = style_of(params["layout"])
        specs = object_specs(
            params["num_objects"], params["seed"], params["thin_fraction"], size, style
        )
        return cls(params, specs, image_objects(params["num_images"], params["num_objects"]))

    def scene(self, index: int) -> Scene:
        rng = np.random.default_rng([self.params["seed"], 1, index])
        size = tuple(self.params["image_size"])
        return make_scene(
            self.specs[self.owners[index]], rng, size, style_of(self.params["layout"])
        )


def iter_scenes(
    num_images: int = 300,
    num_objects: int | None = None,
    seed: int = 0,
    layout: str = "cornell",
    image_size: tuple[int, int] | None = None,
    thin_fraction: float = 0.25,
) -> Iterator[tuple[int, Scene]]:
    """Yield ``(image index, Scene)`` for the dataset these parameters define (what is written)."""
    plan = _Plan.build(
        _resolve_params(num_images, num_objects, seed, layout, image_size, thin_fraction)
    )
    for index in range(plan.params["num_images"]):
        yield index, plan.scene(index)


_WORKER: dict = {}  # per worker process: the plan, the output folder, the parent's pid


def _worker_init(plan: _Plan, out: Path) -> None:
    cv2.setNumThreads(1)  # one process per core already
    torch.set_num_threads(1)
    _WORKER.update(plan=plan, out=out, parent=os.getppid())


def _make_and_write(index: int, plan: _Plan | None = None, out: Path | None = None) -> dict:
    """Make image ``index``, write its files with the layout's writer; return what the manifest needs."""
    if plan is None:
        if os.getppid() != _WORKER["parent"]:  # orphaned (the parent was killed): stop writing
            raise SystemExit(1)
        plan, out = _WORKER["plan"], _WORKER["out"]
    fmt = get_format(plan.params["layout"], key="layout")
    scene = plan.scene(index)
    owner = plan.owners[index]
    frame = FrameToWrite(
        index=index,
        object_id=scene.spec.object_id,
        view=index - plan.owners.index(owner),
        rgb=scene.rgb,
        depth=scene.depth,
        sensor_depth=scene.sensor_depth,
        mask=scene.mask,
        grasps=scene.grasps,
        negatives=scene.negatives,
    )
    stem = fmt.write_sample(out, frame)
    return {
        "index": index,
        "object": owner,
        "stem": stem,
        "positives": len(scene.grasps),
        "negatives": len(scene.negatives) if fmt.has_negatives else 0,
    }


def _default_workers(num_images: int) -> int:
    cores = (
        len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    )
    return max(1, min(cores, 8, num_images // 16))  # a pool only pays off for dozens of images


def generate_synthetic(
    out: Path,
    num_images: int = 300,
    num_objects: int | None = None,
    seed: int = 0,
    layout: str = "cornell",
    image_size: tuple[int, int] | None = None,
    thin_fraction: float = 0.25,
    progress: bool = True,
    overwrite: bool = False,
    workers: int | None = None,
) -> Path:
    """Write a synthetic dataset in ``layout``'s real on-disk format into ``out``; return ``out``.

    ``image_size`` (height, width) defaults to the layout's (480x640 Cornell, 1024x1024 Jacquard);
    ``num_objects`` to ``num_images / 3.7`` (Cornell's ratio). Cornell also gets ``object_ids.csv``
    (``image_id,object_id``). ``manifest.json`` (parameters, counts, objects) is written last.
    ``workers`` processes share the images (default: one per core, up to 8; the files do not
    depend on it). Raises ``FileExistsError`` when ``out`` is not empty (unless ``overwrite``),
    ``ValueError`` for bad parameters.
    """
    params = _resolve_params(num_images, num_objects, seed, layout, image_size, thin_fraction)
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise FileExistsError(
                f"{out}: folder is not empty (pass overwrite=True / --overwrite to replace it)"
            )
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    plan = _Plan.build(params)
    workers = _default_workers(params["num_images"]) if workers is None else max(1, int(workers))
    bar = tqdm(
        total=params["num_images"], disable=not progress, desc=f"synthetic {layout}", unit="img"
    )
    results = []
    if workers == 1:
        for index in range(params["num_images"]):
            results.append(_make_and_write(index, plan, out))
            bar.update()
    else:
        # spawn, not fork: a forked child can deadlock on a thread pool (OpenMP, OpenCV) that the
        # parent had started; the files do not depend on the start method.
        context = multiprocessing.get_context("spawn")
        with context.Pool(workers, initializer=_worker_init, initargs=(plan, out)) as pool:
            for result in pool.imap_unordered(
                _make_and_write, range(params["num_images"]), chunksize=4
            ):
                results.append(result)
                bar.update()
    bar.close()
    results.sort(key=lambda r: r["index"])

    objects = {}
    for result in results:
        spec = plan.specs[result["object"]]
        entry = objects.setdefault(
            spec.object_id,
            {"object_id": spec.object_id, "family": spec.family, "thin": spec.thin, "images": []},
        )
        entry["images"].append(result["stem"])
    fmt = get_format(layout, key="layout")
    if fmt.write_index is not None:
        fmt.write_index(out, [(r["stem"], str(plan.specs[r["object"]].object_id)) for r in results])
    counts = {
        "images": len(results),
        "objects": len(objects),
        "thin_objects": sum(e["thin"] for e in objects.values()),
        "positives": sum(r["positives"] for r in results),
        "negatives": sum(r["negatives"] for r in results),
    }
    manifest = {
        "generator": "vergnet.data.synthetic",
        "version": GENERATOR_VERSION,
        "params": params,
        "counts": counts,
        "objects": list(objects.values()),
    }
    (out / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
    return out


def params_key(params: dict) -> str:
    """Short hash of resolved parameters and the generator version: the cache folder's suffix."""
    text = json.dumps({"version": GENERATOR_VERSION, **params}, sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:10]


def cache_name(**params) -> str:
    """The cache folder name ``<layout>-<key>`` of these parameters (``ensure_synthetic``'s)."""
    resolved = _resolve_params(**params)
    return f"{resolved['layout']}-{params_key(resolved)}"


def ensure_synthetic(root: Path, **params) -> Path:
    """A synthetic dataset under ``root``, generated on first use: ``<root>/<layout>-<key>/``.

    ``params`` are ``generate_synthetic``'s (``progress`` and ``workers`` do not change the data).
    A folder holding ``manifest.json`` is complete and reused; one without it (left by an older
    version) is replaced. Generation happens in an owner-named scratch folder beside the target
    (``vergnet.data.scratch``), moved into place with ``os.replace`` when complete: readers never
    see a half-written dataset, two processes racing for the same dataset both end up with it,
    and scratch folders of killed runs are removed (and logged) by the next call.
    """
    progress = params.pop("progress", True)
    workers = params.pop("workers", None)
    allowed = set(inspect.signature(_resolve_params).parameters)
    unknown = set(params) - allowed
    if unknown:
        raise ValueError(
            f"ensure_synthetic: unknown parameter(s) {sorted(unknown)}; expected {sorted(allowed)}"
        )
    resolved = _resolve_params(**params)
    final = Path(root) / f"{resolved['layout']}-{params_key(resolved)}"
    return cached_build(
        final,
        MANIFEST,
        lambda scratch: generate_synthetic(scratch, progress=progress, workers=workers, **resolved),
        "synthetic generator",
        legacy=LEGACY_SCRATCH,
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("data/synthetic"),
        help="output folder (with --cache: the cache root)",
    )
    parser.add_argument("--num-images", type=int, default=300)
    parser.add_argument("--num-objects", type=int, default=None, help="default: num_images / 3.7")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--layout", choices=format_names(), default="cornell")
    parser.add_argument(
        "--size",
        type=int,
        nargs=2,
        metavar=("HEIGHT", "WIDTH"),
        default=None,
        help="default: 480 640 (cornell), 1024 1024 (jacquard)",
    )
    parser.add_argument("--thin-fraction", type=float, default=0.25)
    parser.add_argument(
        "--cache",
        action="store_true",
        help="use ensure_synthetic: write <out>/<layout>-<hash>/ once",
    )
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty --out")
    parser.add_argument(
        "--workers", type=int, default=None, help="processes (default: one per core)"
    )
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args(argv)
    params = {
        "num_images": args.num_images,
        "num_objects": args.num_objects,
        "seed": args.seed,
        "layout": args.layout,
        "image_size": args.size,
        "thin_fraction": args.thin_fraction,
    }
    start = time.perf_counter()
    if args.cache:
        path = ensure_synthetic(
            args.out, progress=not args.no_progress, workers=args.workers, **params
        )
    else:
        path = generate_synthetic(
            args.out,
            progress=not args.no_progress,
            overwrite=args.overwrite,
            workers=args.workers,
            **params,
        )
    elapsed = time.perf_counter() - start
    counts = json.loads((path / MANIFEST).read_text())["counts"]
    print(
        f"{path}: {counts['images']} images of {counts['objects']} objects ({counts['thin_objects']} thin), "
        f"{counts['positives']} positive / {counts['negatives']} negative grasps; "
        f"{elapsed:.1f} s ({counts['images'] / max(elapsed, 1e-9):.1f} images/s, cached runs are instant)"
    )
