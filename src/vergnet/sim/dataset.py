"""A simulated grasp dataset in Jacquard's layout, labelled by simulated grasps.

Every image is one single-object scene (``vergnet.sim.scene``) of a *train-split* object (the
test objects of the robot experiment never appear), rendered well lit by the D435-like camera
(the DataModule darkens online, as for Cornell and Jacquard). Labels follow Jacquard's own
method: antipodal candidates sampled on the object mask (``vergnet.sim.labels``), each kept only
if it succeeds as a full simulated grasp. A scene whose candidates all fail is redrawn (new pose,
scale, light) up to ``MAX_REDRAWS`` times, then kept with no grasp; the manifest counts both.

Files, as the Jacquard reader (``vergnet.data.jacquard``) expects, ``<root>/<object>/<i>_<object>_``
+ ``RGB.png``, ``perfect_depth.tiff`` (float32 m, LZW), ``stereo_depth.tiff`` (the sensor model
of ``sim.camera``, -1 = invalid), ``mask.png`` (0 / 255) and ``grasps.txt`` (``x;y;theta;w;h``,
theta through ``grasps_to_jacquard``: Jacquard's sign convention). ``manifest.json``, written
last, holds the parameters, the simulator's settings, the object split and the label counts.

Scene i shows object ``objects[i % num_objects]`` (its view ``i // num_objects``; see
``object_list``); every draw comes from
``scene_rng(seed, "dataset", i, redraw)``: the same parameters give the same files whatever the
number of workers. ``ensure_sim_dataset`` caches a dataset under ``<root>/sim-<hash>/``.

CLI: ``python -m vergnet.sim.dataset --out data/sim --num-scenes 300 [--workers 2]``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing
import os
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import tifffile
import torch
from tqdm import tqdm

from vergnet.data.scratch import cached_build
from vergnet.grasp import grasps_to_jacquard
from vergnet.sim.camera import sensor_depth
from vergnet.sim.config import SimConfig
from vergnet.sim.gripper import Gripper
from vergnet.sim.labels import label_scene, sample_candidates
from vergnet.sim.objects import TEST_RANDOM, catalogue, excluded
from vergnet.sim.scene import World, sample_scene, scene_rng

GENERATOR_VERSION = 2  # bump when the output changes: it is part of the cache key
MANIFEST = "manifest.json"
MAX_REDRAWS = 2
PARAMS = ("num_images", "seed", "objects", "num_objects", "image_size", "candidates")


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


def resolve_params(
    num_images: int = 300,
    seed: int = 0,
    objects: str = "train",
    num_objects: int | None = None,
    image_size: tuple[int, int] | list[int] | None = None,
    candidates: int = 12,
    layout: str = "jacquard",
    generator: str = "sim",
) -> dict:
    """Check and complete the parameters (ValueError naming the one that is wrong).

    num_images: scenes (one image each); objects: the split ("train"; "test" for a fine-tuning
    set of the robot experiment's own objects, as the paper's 111 images); num_objects: how many of the split's objects (default: a third of num_images, so each
    is seen about 3 times, like Jacquard's ~5 views); image_size: (height, width), default the
    camera's 480 x 640 (the focal length scales with the width); candidates: simulated grasps per
    image. ``layout`` / ``generator`` are accepted for the DataModule's generic call and must be
    "jacquard" / "sim".
    """
    if layout != "jacquard":
        raise ValueError(
            f"sim dataset: layout must be 'jacquard' (its only layout), got {layout!r}"
        )
    if generator != "sim":
        raise ValueError(f"sim dataset: generator must be 'sim', got {generator!r}")
    if not isinstance(num_images, int) or isinstance(num_images, bool) or num_images < 1:
        raise ValueError(f"sim dataset: num_images must be an integer >= 1, got {num_images!r}")
    if objects not in ("train", "test"):
        raise ValueError(f"sim dataset: objects must be 'train' or 'test', got {objects!r}")
    if not isinstance(candidates, int) or candidates < 1:
        raise ValueError(f"sim dataset: candidates must be an integer >= 1, got {candidates!r}")
    pool = len(catalogue()[objects])
    if num_objects is None:
        num_objects = max(1, min(pool, -(-num_images // 3)))
    if not isinstance(num_objects, int) or not 1 <= num_objects <= pool:
        raise ValueError(
            f"sim dataset: num_objects must be in [1, {pool}] (usable {objects} objects), "
            f"got {num_objects!r}"
        )
    if image_size is not None:
        image_size = [int(v) for v in image_size]
        if len(image_size) != 2 or min(image_size) < 32:
            raise ValueError(
                f"sim dataset: image_size must be [height, width] >= 32, got {image_size}"
            )
    return {
        "num_images": int(num_images),
        "seed": int(seed),
        "objects": objects,
        "num_objects": int(num_objects),
        "image_size": image_size,
        "candidates": int(candidates),
    }


def sim_config(params: dict) -> SimConfig:
    """The simulator's settings for the dataset: the defaults, at ``image_size``."""
    config = SimConfig()
    if params["image_size"] is not None:
        h, w = params["image_size"]
        k = w / config.camera.width
        config = replace(
            config,
            camera=replace(
                config.camera, width=w, height=h, fx=config.camera.fx * k, fy=config.camera.fy * k
            ),
        )
    return config


def object_list(params: dict) -> list[str]:
    """The dataset's objects: train -> the first ``num_objects`` of a seeded permutation of the
    split; test -> the first ``num_objects`` in catalogue order, the very objects that
    ``simulate.py sim.num_objects=N`` grasps (the paper fine-tunes on its robot's objects)."""
    pool = [a.id for a in catalogue()[params["objects"]]]
    if params["objects"] == "test":
        return pool[: params["num_objects"]]
    order = scene_rng(params["seed"], "dataset", "objects").permutation(len(pool))
    return [pool[i] for i in order[: params["num_objects"]]]


def params_key(params: dict) -> str:
    text = json.dumps({"version": GENERATOR_VERSION, **params}, sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:10]


# --------------------------------------------------------------------------------------------
# Writing one image
# --------------------------------------------------------------------------------------------


def write_jacquard_image(
    out: Path,
    object_name: str,
    index: int,
    rgb: np.ndarray,
    perfect_depth: np.ndarray,
    stereo_depth: np.ndarray,
    mask: np.ndarray,
    grasps: np.ndarray,
) -> str:
    """Jacquard's five files for one image -> its stem ``<index>_<object_name>``.

    rgb (H, W, 3) uint8; depths (H, W) float32 m (stereo: -1 where invalid); mask (H, W) bool;
    grasps ``[N, 5]`` rows (x, y, angle, opening, jaw) in our convention, written as Jacquard's
    ``x;y;theta;w;h`` lines (theta in degrees, Jacquard's sign) by ``grasps_to_jacquard``.
    """
    folder = out / object_name
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"{index}_{object_name}"
    for name, image in (
        ("RGB", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)),
        ("mask", mask.astype(np.uint8) * 255),
    ):
        if not cv2.imwrite(str(folder / f"{stem}_{name}.png"), image):
            raise OSError(f"{folder / f'{stem}_{name}.png'}: cv2.imwrite failed")
    for name, depth in (("perfect_depth", perfect_depth), ("stereo_depth", stereo_depth)):
        tifffile.imwrite(
            folder / f"{stem}_{name}.tiff",
            np.asarray(depth, np.float32),
            compression="lzw",
            metadata=None,
        )
    rows = grasps_to_jacquard(torch.from_numpy(np.asarray(grasps, np.float64).reshape(-1, 5)))
    lines = "".join(";".join(f"{v:.3f}" for v in row) + "\n" for row in rows.numpy())
    (folder / f"{stem}_grasps.txt").write_text(lines)
    return stem


# --------------------------------------------------------------------------------------------
# Scenes
# --------------------------------------------------------------------------------------------


class SceneMaker:
    """Makes and writes dataset images in one process (one pybullet connection)."""

    def __init__(self, params: dict, out: Path):
        self.params = params
        self.out = Path(out)
        self.config = sim_config(params)
        self.objects = object_list(params)
        self.world = World(self.config)
        self.gripper = Gripper(
            self.world.client, self.config.gripper, self.config.physics.time_step
        )

    def make(self, index: int) -> dict:
        """Scene ``index``: build, render, label, write -> what the manifest needs."""
        start = time.perf_counter()
        object_id = self.objects[index % len(self.objects)]
        view = index // len(self.objects)
        stats = {"drawn": 0, "too_wide": 0, "off_axis": 0, "candidates": 0, "tried": 0}
        outcomes: dict[str, int] = {}
        seconds = {"scene": 0.0, "render": 0.0, "labels": 0.0}
        for redraw in range(MAX_REDRAWS + 1):
            rng = scene_rng(self.params["seed"], "dataset", index, redraw)
            t0 = time.perf_counter()
            spec = sample_scene(self.config, "single", [object_id], rng)
            self.world.build(spec)
            t1 = time.perf_counter()
            frame = self.world.camera.render(self.world.client, self.world.light)
            t2 = time.perf_counter()
            body = next(iter(self.world.objects))
            mask = frame.mask(body)
            rows, draw = sample_candidates(
                mask, frame.depth, self.world.camera, self.config, rng, self.params["candidates"]
            )
            for key in ("drawn", "too_wide", "off_axis", "candidates"):
                stats[key] += draw[key]
            kept, results = label_scene(self.world, self.gripper, spec, rows, frame.depth)
            t3 = time.perf_counter()
            seconds["scene"] += t1 - t0
            seconds["render"] += t2 - t1
            seconds["labels"] += t3 - t2
            stats["tried"] += len(rows)
            for result in results:
                outcomes[result] = outcomes.get(result, 0) + 1
            if len(kept):
                break
        stereo = sensor_depth(frame.depth, self.config.camera, rng)
        stereo = np.where(stereo > 0, stereo, -1.0).astype(np.float32)
        stem = write_jacquard_image(
            self.out, object_id, view, frame.rgb, frame.depth, stereo, mask, kept
        )
        return {
            "index": index,
            "object": object_id,
            "stem": stem,
            "positives": len(kept),
            "redraws": redraw,
            "outcomes": outcomes,
            **stats,
            "seconds": time.perf_counter() - start,
            "seconds_split": seconds,  # build + settle, render, candidates + simulated grasps
        }


_MAKER: dict = {}


def _worker_init(params: dict, out: Path) -> None:
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    _MAKER["maker"] = SceneMaker(params, out)


def _make(index: int) -> dict:
    return _MAKER["maker"].make(index)


def generate_sim_dataset(
    out: Path, progress: bool = True, workers: int | None = None, **params
) -> Path:
    """Write the dataset into ``out`` (which must be empty or absent); return ``out``."""
    params = resolve_params(**params)
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f"{out}: folder is not empty")
    out.mkdir(parents=True, exist_ok=True)
    n = params["num_images"]
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    workers = max(1, min(cores or 1, 8, n)) if workers is None else max(1, min(int(workers), n))
    bar = tqdm(total=n, desc="sim dataset", unit="scene", disable=not progress)
    results = []
    if workers == 1:
        maker = SceneMaker(params, out)
        try:
            for index in range(n):
                results.append(maker.make(index))
                bar.update()
        finally:
            maker.world.close()
    else:
        context = multiprocessing.get_context("spawn")
        with context.Pool(workers, initializer=_worker_init, initargs=(params, out)) as pool:
            for result in pool.imap_unordered(_make, range(n)):
                results.append(result)
                bar.update()
    bar.close()
    results.sort(key=lambda r: r["index"])
    _write_manifest(out, params, results)
    return out


def _write_manifest(out: Path, params: dict, results: list[dict]) -> None:
    objects: dict[str, list[str]] = {}
    outcomes: dict[str, int] = {}
    for r in results:
        objects.setdefault(r["object"], []).append(r["stem"])
        for key, value in r["outcomes"].items():
            outcomes[key] = outcomes.get(key, 0) + value
    total = lambda key: sum(r[key] for r in results)  # noqa: E731
    counts = {
        "images": len(results),
        "objects": len(objects),
        "positives": total("positives"),
        "images_without_grasps": sum(r["positives"] == 0 for r in results),
        "redraws": total("redraws"),
        "candidates_drawn": total("drawn"),
        "rejected_too_wide": total("too_wide"),
        "rejected_off_axis": total("off_axis"),
        "candidates_tried": total("tried"),
        "candidates_kept": total("positives"),
        "trial_outcomes": outcomes,
        "seconds_per_scene": total("seconds") / max(len(results), 1),
    }
    manifest = {
        "generator": "vergnet.sim.dataset",
        "version": GENERATOR_VERSION,
        "params": params,
        "counts": counts,
        "split": {
            "objects": params["objects"],
            "rule": (
                f"test = random_urdfs {TEST_RANDOM.start:03d}-{TEST_RANDOM.stop - 1:03d} and duck, "
                "teddy; train = the rest of random_urdfs and mug, jenga"
            ),
            "excluded": excluded(),
        },
        "settings": sim_config(params).to_dict(),
        "objects": [{"object_id": k, "images": v} for k, v in objects.items()],
    }
    (out / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")


# --------------------------------------------------------------------------------------------
# The cache
# --------------------------------------------------------------------------------------------


def ensure_sim_dataset(root: Path, **params) -> Path:
    """A simulated dataset under ``root``, generated on first use: ``<root>/sim-<key>/``.

    Same contract as ``vergnet.data.synthetic.ensure_synthetic``: ``params`` are
    ``resolve_params``'s (``progress`` and ``workers`` do not change the data; unknown ones are
    an error); a folder holding ``manifest.json`` is complete and reused; one without it (an
    interrupted run) is replaced; generation happens in a temporary sibling moved into place
    when complete (``vergnet.data.scratch.cached_build``), so readers never see half a dataset,
    two processes racing for the same one both end up with it, and the scratch folders of killed
    runs are removed (and logged) by the next call.
    """
    progress = params.pop("progress", True)
    workers = params.pop("workers", None)
    allowed = {*PARAMS, "layout", "generator"}
    unknown = set(params) - allowed
    if unknown:
        raise ValueError(
            f"ensure_sim_dataset: unknown parameter(s) {sorted(unknown)}; expected {sorted(allowed)}"
        )
    resolved = resolve_params(**params)
    final = Path(root) / f"sim-{params_key(resolved)}"
    return cached_build(
        final,
        MANIFEST,
        lambda scratch: generate_sim_dataset(
            scratch, progress=progress, workers=workers, **resolved
        ),
        "simulated dataset generator",
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m vergnet.sim.dataset",
        description="Render a Jacquard-format grasp dataset in pybullet, labelled by simulated "
        "grasps (cached under <out>/sim-<hash>/).",
    )
    parser.add_argument("--out", type=Path, default=Path("data/sim"))
    parser.add_argument("--num-scenes", type=int, default=300, help="images (one scene each)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--objects", choices=("train", "test"), default="train")
    parser.add_argument("--num-objects", type=int, default=None)
    parser.add_argument("--candidates", type=int, default=12, help="simulated grasps per image")
    parser.add_argument("--image-size", type=int, nargs=2, metavar=("H", "W"), default=None)
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args(argv)
    path = ensure_sim_dataset(
        args.out,
        num_images=args.num_scenes,
        seed=args.seed,
        objects=args.objects,
        num_objects=args.num_objects,
        candidates=args.candidates,
        image_size=args.image_size,
        workers=args.workers,
    )
    counts = json.loads((path / MANIFEST).read_text())["counts"]
    print(
        f"{path}: {counts['images']} images of {counts['objects']} objects; "
        f"{counts['candidates_kept']} of {counts['candidates_tried']} simulated grasps kept"
    )


if __name__ == "__main__":
    main()
