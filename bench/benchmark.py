"""Side-by-side benchmark of VERGNet and its baselines, in ONE run on ONE machine.

    python bench/benchmark.py [--quick] [--out bench/results/<name>.json] [--device auto|cpu|cuda]
                              [--sizes 224] [--repeats N] [--train-size 112 --train-width 0.5]

Sections (each printed as a table and written to the JSON file):

1. complexity: parameters and multiply-accumulates (MACs = FLOPs / 2, counted by
   ``torch.utils.flop_counter.FlopCounterMode``: convolutions, transposed convolutions and linear
   layers) per image at every ``--sizes``; VERGNet both as its grasp path and with the
   enhancement head.
2. inference: latency per image, eval mode, ``torch.inference_mode``, batch 1 and 8, for
   VERGNet's grasp path (``forward(x)``), VERGNet with the enhancement head
   (``forward(x, rgb_dark)``), GR-ConvNet, GR-ConvNet2, GG-CNN2 (RGB-D and depth) and AlexNet.
3. training step: forward + loss (vergnet.losses, the functions training uses) + backward + Adam
   step, batch 8, per image; VERGNet with B_FE (enhancement losses on) and without. At the
   main scale (``--sizes[0]``, ``--width``) and at the CPU-default scale (``--train-size``,
   ``--train-width``; what ``make train`` runs).
4. decoding + metric: ``decode_grasp_maps`` (top-1, default DecodeConfig) + ``GraspAccuracy.update``
   on maps encoded from ~10 ground-truth rectangles per image, per image; timed inside the
   training loop, so that its ratio to the training step sees the same background load.
5. data loading: images/s of the synthetic DataModule's train loader (training augmentation,
   low light g = 1.5) for each input size and number of workers, plus a per-stage profile of one
   sample (decode, darken, warp, encode), all on CPU.
6. ratios and targets: each target, its measured value, PASS / FAIL.

Every timing interleaves the configurations run by run (the order rotates each repeat), after
warm-up, so all of them see the same background load; tables give the median and the
inter-quartile range (IQR = q75 - q25). On CUDA the models run on the GPU (synchronised around
every timing); data loading is always CPU work. See bench/README.md.
"""

from __future__ import annotations

import argparse
import cProfile
import datetime
import json
import math
import os
import platform
import pstats
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import torch
from torch import Tensor, nn
from torch.utils.flop_counter import FlopCounterMode

from vergnet.config import scaled
from vergnet.data.datamodule import GraspDataModule
from vergnet.data.depth import inpaint_depth, read_depth, read_rgb
from vergnet.grasp_maps import DecodeConfig, decode_grasp_maps, encode_grasp_maps
from vergnet.heads import enhancement_modules, head_of
from vergnet.losses import enhancement_loss, grasp_loss, regression_loss, total_loss
from vergnet.metrics import GraspAccuracy
from vergnet.models import MODELS, count_parameters, encode_regression

REPO = Path(__file__).resolve().parents[1]
OPENING_SCALE = 150.0  # px, conf/decode/default.yaml
LOWLIGHT = {"mode": "gamma", "gamma": 1.5, "noise_mean": 0.0, "noise_std": 0.03}  # the default job
LATENCY_TARGET = 1.15  # VERGNet grasp path / GR-ConvNet, same run
DECODE_TARGET = 0.05  # decode + metric per image / VERGNet training step per image
LOADER_TARGET = 2.0  # loader images/s (most workers) / VERGNet training images/s

# Inference variants: name -> (model, input channels, run the enhancement head).
INFER = {
    "vergnet": ("vergnet", 4, False),
    "vergnet+enh": ("vergnet", 4, True),
    "grconvnet": ("grconvnet", 4, False),
    "grconvnet2": ("grconvnet2", 4, False),
    "ggcnn2": ("ggcnn2", 4, False),
    "ggcnn2-depth": ("ggcnn2", 1, False),
    "alexnet": ("alexnet", 4, False),
}
# Training variants: name -> (model, B_FE on). All RGB-D.
TRAIN = {
    "vergnet": ("vergnet", False),
    "vergnet+bfe": ("vergnet", True),
    "grconvnet": ("grconvnet", False),
    "grconvnet2": ("grconvnet2", False),
    "ggcnn2": ("ggcnn2", False),
    "alexnet": ("alexnet", False),
}
DECODE = "decode+metric"  # the extra entry of the main training interleave


# -----------------------------------------------------------------------------
# Timing and statistics


def summarize(values: list[float]) -> dict:
    """Median, quartiles (inclusive method) and IQR of a list of numbers; ``runs`` keeps them all."""
    if not values:
        raise ValueError("summarize: no values")
    q25, med, q75 = (
        statistics.quantiles(values, n=4, method="inclusive") if len(values) > 1 else values * 3
    )
    return {"median": med, "q25": q25, "q75": q75, "iqr": q75 - q25, "runs": list(values)}


def make_sync(device: torch.device) -> Callable[[], None]:
    """A barrier before / after each timing: CUDA kernels run asynchronously."""
    if device.type == "cuda":
        return lambda: torch.cuda.synchronize(device)
    return lambda: None


def interleaved(
    fns: dict[str, Callable[[], object]], warmup: int, repeats: int, sync: Callable[[], None]
) -> dict[str, list[float]]:
    """Seconds per call of each function: ``warmup`` untimed rounds, then ``repeats`` timed rounds.

    Each round calls every function once, in an order rotated by one each round, so that a burst
    of background load hits all of them alike and none always follows the same neighbour.
    """
    names = list(fns)
    for _ in range(warmup):
        for name in names:
            fns[name]()
    times: dict[str, list[float]] = {name: [] for name in names}
    for r in range(repeats):
        k = r % len(names)
        for name in names[k:] + names[:k]:
            sync()
            start = time.perf_counter()
            fns[name]()
            sync()
            times[name].append(time.perf_counter() - start)
    return times


# -----------------------------------------------------------------------------
# The machine


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def available_cores() -> int:
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
        )
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def machine_info(device: torch.device) -> dict:
    info = {
        "device": device.type,
        "figures": "GPU" if device.type == "cuda" else "CPU",
        "cpu": cpu_model(),
        "cores": available_cores(),
        "logical_cpus": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "torch": torch.__version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "git_commit": git_commit(),
        "loadavg_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }
    load = (info["loadavg_start"] or [0.0])[0]
    if load > info["cores"] - info["torch_threads"] + 0.5:
        # With every core taken, an OpenMP thread that loses its core stalls the others at each
        # barrier: multi-threaded timings then inflate far more than single-threaded ones.
        info["busy"] = (
            f"load average {load:.1f} on {info['cores']} cores before the run: timings include "
            f"other processes' work (try --threads 1, or a quiet machine)"
        )
    if device.type == "cuda":
        info["gpu"] = torch.cuda.get_device_name(device)
        info["cuda"] = torch.version.cuda
        info["cudnn_benchmark"] = torch.backends.cudnn.benchmark
    return info


# -----------------------------------------------------------------------------
# Models and inputs


def build_model(name: str, in_channels: int, width: float) -> nn.Module:
    """One network as conf/model/<name>.yaml builds it at ``width`` (channels = 32 x width;
    GG-CNN2's filters are fixed, AlexNet's width scales its FC layers)."""
    cls = MODELS[name]
    if name in ("vergnet", "grconvnet", "grconvnet2"):
        return cls(in_channels=in_channels, channels=scaled(32, width))
    if name == "alexnet":
        return cls(in_channels=in_channels, width=width)
    return cls(in_channels=in_channels)


def random_grasps(count: int, size: int, gen: torch.Generator) -> Tensor:
    """``count`` grasp rows Tensor[count, 5] around one object near the image centre, with
    Cornell-like sizes at 224 px (opening 22-67 px, jaw 11-27 px), scaled with ``size``."""
    u = torch.rand(count, 5, generator=gen)
    centre = size * (0.35 + 0.3 * torch.rand(2, generator=gen))
    xy = centre + 0.08 * size * torch.randn(count, 2, generator=gen)
    return torch.stack(
        [
            xy[:, 0].clamp(0, size - 1),
            xy[:, 1].clamp(0, size - 1),
            (u[:, 2] - 0.5) * math.pi,
            size * (0.1 + 0.2 * u[:, 3]),
            size * (0.05 + 0.07 * u[:, 4]),
        ],
        dim=1,
    )


def synthetic_batch(batch: int, size: int, gt_per_image: int, device: torch.device) -> dict:
    """A training batch as ``collate_grasp_batch`` builds it (x, rgb_dark, maps, grasps), with
    target maps encoded from random rectangles, plus AlexNet's regression target."""
    gen = torch.Generator().manual_seed(0)
    grasps = [random_grasps(gt_per_image, size, gen) for _ in range(batch)]
    encoded = [encode_grasp_maps(g, (size, size), OPENING_SCALE) for g in grasps]
    maps = {k: torch.stack([m[k] for m in encoded]).to(device) for k in encoded[0]}
    return {
        "x": torch.rand(batch, 4, size, size, generator=gen).to(device),
        "rgb_dark": (0.3 * torch.rand(batch, 3, size, size, generator=gen)).to(device),
        "maps": maps,
        "grasps": [g.to(device) for g in grasps],
        "regression": encode_regression(
            torch.stack([g[0] for g in grasps]), size, size, OPENING_SCALE
        ).to(device),
    }


def predicted_maps(batch: dict, noise: float = 0.1) -> dict[str, Tensor]:
    """Plausible network output: the target maps with Gaussian noise (a trained net's maps)."""
    gen = torch.Generator().manual_seed(1)
    out = {}
    for key, target in batch["maps"].items():
        n = torch.randn(target.shape, generator=gen).to(target.device)
        out[key] = target * (0.8 if key == "quality" else 1.0) + noise * n
    return out


# -----------------------------------------------------------------------------
# 1. Parameters and MACs


def count_macs(model: nn.Module, x: Tensor, rgb_dark: Tensor | None) -> int:
    """Multiply-accumulates of one forward pass (FlopCounterMode counts 2 FLOPs per MAC)."""
    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        model(x, rgb_dark=rgb_dark)
    return counter.get_total_flops() // 2


def complexity_section(sizes: list[int], width: float, device: torch.device) -> dict:
    """{size: {variant: {parameters, grasp_path_parameters, macs, gmacs}}}, MACs per image."""
    out: dict = {}
    for size in sizes:
        rows = {}
        for variant, (name, channels, enhance) in INFER.items():
            model = build_model(name, channels, width).to(device).eval()
            x = torch.rand(1, channels, size, size, device=device)
            rgb = torch.rand(1, 3, size, size, device=device) if enhance else None
            params = count_parameters(model)
            if not enhance:  # the grasp path never touches the enhancement modules
                for module_name in enhancement_modules(model):
                    params -= count_parameters(getattr(model, module_name))
            macs = count_macs(model, x, rgb)
            rows[variant] = {"parameters": params, "macs": macs, "gmacs": macs / 1e9}
        out[str(size)] = rows
    return out


# -----------------------------------------------------------------------------
# 2. Inference latency


def inference_section(
    sizes: list[int],
    batches: list[int],
    width: float,
    device: torch.device,
    warmup: int,
    repeats: int,
) -> dict:
    """{size: {batch: {variant: ms/image stats}}}; the variants of one (size, batch) interleave."""
    sync = make_sync(device)
    torch.manual_seed(0)
    models = {}
    for name, channels in {(n, c) for n, c, _ in INFER.values()}:
        models[name, channels] = build_model(name, channels, width).to(device).eval()
    out: dict = {}
    for size in sizes:
        out[str(size)] = {}
        for batch in batches:
            x4 = torch.rand(batch, 4, size, size, device=device)
            inputs = {4: x4, 1: x4[:, :1].contiguous()}
            rgb = 0.3 * torch.rand(batch, 3, size, size, device=device)
            fns = {}
            for variant, (name, channels, enhance) in INFER.items():
                model, x, dark = models[name, channels], inputs[channels], rgb if enhance else None

                def run(model=model, x=x, dark=dark):
                    with torch.inference_mode():
                        model(x, rgb_dark=dark)

                fns[variant] = run
            times = interleaved(fns, warmup, repeats, sync)
            out[str(size)][str(batch)] = {
                v: summarize([1000 * t / batch for t in ts]) for v, ts in times.items()
            }
    return out


# -----------------------------------------------------------------------------
# 3. Training step (+ 4. decoding and metric, timed in the same interleave)


def train_step_fn(model: nn.Module, batch: dict, enhance: bool) -> Callable[[], float]:
    """One optimisation step as GraspModule takes it: forward, L_total, backward, Adam."""
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    model.train()
    grasp_kind = head_of(model).name == "regression"

    def step() -> float:
        out = model(batch["x"], rgb_dark=batch["rgb_dark"] if enhance else None)
        if grasp_kind:
            loss = regression_loss(out["grasp"], batch["regression"])["total"]
        else:
            grasp = grasp_loss(out, batch["maps"])["total"]
            enh = None
            if enhance:
                enh = enhancement_loss(out["enhanced"], batch["rgb_dark"], out["curves"])["total"]
            loss = total_loss(grasp, enh)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        return loss.detach()

    return step


def decode_metric_fn(batch: dict, inner: int) -> tuple[Callable[[], None], GraspAccuracy]:
    """``inner`` rounds of decode (top-1, default DecodeConfig) + GraspAccuracy.update."""
    maps = predicted_maps(batch)
    cfg = DecodeConfig()
    metric = GraspAccuracy().to(batch["x"].device)

    def run() -> None:
        for _ in range(inner):
            preds, _ = decode_grasp_maps(
                maps["quality"], maps["cos"], maps["sin"], maps["opening"], cfg
            )
            metric.update(preds, batch["grasps"])

    return run, metric


def train_section(
    size: int,
    width: float,
    batch_size: int,
    device: torch.device,
    warmup: int,
    repeats: int,
    gt_per_image: int,
    decode_inner: int = 5,
) -> dict:
    """Training step of every variant at one scale and decode + metric (``decode_inner`` rounds
    per call), all in one interleave. Times per image; "decode_metric" is popped by ``main``."""
    sync = make_sync(device)
    torch.manual_seed(0)
    batch = synthetic_batch(batch_size, size, gt_per_image, device)
    fns: dict[str, Callable[[], object]] = {}
    for variant, (name, enhance) in TRAIN.items():
        fns[variant] = train_step_fn(build_model(name, 4, width).to(device), batch, enhance)
    fns[DECODE], metric = decode_metric_fn(batch, decode_inner)
    times = interleaved(fns, warmup, repeats, sync)
    models = {}
    for variant in TRAIN:
        stats = summarize([1000 * t / batch_size for t in times[variant]])
        models[variant] = {"ms_per_image": stats, "images_per_s": 1000 / stats["median"]}
    decode = summarize([1000 * t / (batch_size * decode_inner) for t in times[DECODE]])
    return {
        "size": size,
        "width": width,
        "batch": batch_size,
        "models": models,
        "decode_metric": {
            "size": size,
            "batch": batch_size,
            "gt_per_image": gt_per_image,
            "ms_per_image": decode,
            "accuracy": float(metric.compute()),  # sanity: noisy copies of the truth mostly hit
        },
    }


# -----------------------------------------------------------------------------
# 5. Data loading


def make_datamodule(args, size: int, workers: int) -> GraspDataModule:
    """The synthetic Cornell-format DataModule as the default training job configures it."""
    synthetic = {"num_images": args.num_images, "seed": 0}
    if args.image_size:
        synthetic["image_size"] = list(args.image_size)
    dm = GraspDataModule(
        format="cornell",
        root=str(args.data_root),
        synthetic=synthetic,
        modality="rgbd",
        input_size=size,
        crop_size=args.crop_size,
        lowlight=LOWLIGHT,
        batch_size=args.batch,
        num_workers=workers,
        verify="quick",
    )
    dm.setup()
    return dm


def forever(loader) -> Iterator[dict]:
    """Batches of a loader over and over (persistent workers survive between epochs)."""
    while True:
        yield from loader


def loading_section(args, sizes: list[int], workers: list[int]) -> dict:
    """{size: {workers: images/s stats}}, iterating each train loader for ``args.load_batches``
    batches per timed run, interleaved. Before each timed run the batches the workers prefetched
    while another loader was timed are drained, so only steady-state production is counted."""
    streams, drain = {}, {}
    for size in sizes:
        for w in workers:
            loader = make_datamodule(args, size, w).train_dataloader()
            streams[size, w] = forever(loader)
            drain[size, w] = 1 + w * (loader.prefetch_factor or 0)
    images: dict = {key: [] for key in streams}

    def run_for(key):
        def run() -> None:
            for _ in range(drain[key]):
                next(streams[key])
            start, count = time.perf_counter(), 0
            for _ in range(args.load_batches):
                count += next(streams[key])["x"].shape[0]
            images[key].append(count / (time.perf_counter() - start))

        return run

    fns = {f"{s}/{w}": run_for((s, w)) for s, w in streams}
    interleaved(fns, warmup=1, repeats=args.load_repeats, sync=lambda: None)
    out: dict = {}
    for (s, w), rates in images.items():
        rates = rates[1:]  # the warm-up round also appended one
        out.setdefault(str(s), {})[str(w)] = {
            "images_per_s": summarize(rates),
            "batches_per_run": args.load_batches,
        }
    return out


def profile_stages(args, size: int, samples: int) -> dict:
    """Where a training sample's time goes, in ms per sample, with 1 torch thread (as in a
    loader worker), on the train dataset exactly as the loader uses it.

    "getitem" is ``dataset[i]`` timed plainly (median over ``samples`` items). "functions" is a
    cProfile of the same calls: cumulative ms per sample of the slowest vergnet functions
    (nested, so they overlap; the profiler adds a little). "files" decodes the files from disk
    (a cached dataset does not repeat that per sample) and "darken" darkens a full float frame,
    i.e. what ``__getitem__`` would pay without a cache and without window darkening.
    """
    ds = make_datamodule(args, size, 0).dataset("train")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    n = max(1, samples)
    try:
        files: dict[str, list[float]] = {}

        def timed(name, fn, *a):
            start = time.perf_counter()
            result = fn(*a)
            files.setdefault(name, []).append(1000 * (time.perf_counter() - start))
            return result

        for i in range(n):
            record = ds.records[i % len(ds)]
            rgb = timed("read_rgb (PNG)", read_rgb, record.rgb_path)
            if record.depth_path is not None:
                depth = timed("read_depth (TIFF)", read_depth, record.depth_path)
                timed("inpaint_depth", inpaint_depth, depth)
            timed("darken full frame (float32)", ds.view.lowlight.apply, rgb, 0)
        ds[0]  # warm-up
        getitem = []
        for i in range(n):
            start = time.perf_counter()
            ds[i % len(ds)]
            getitem.append(1000 * (time.perf_counter() - start))
        profiler = cProfile.Profile()
        profiler.enable()
        for i in range(n):
            ds[i % len(ds)]
        profiler.disable()
    finally:
        torch.set_num_threads(threads)
    functions = {}
    for (file, line, name), (_, _, _, cumulative, _) in pstats.Stats(profiler).stats.items():
        if f"vergnet{os.sep}" in file and name != "__getitem__":
            functions[f"{name} ({Path(file).name}:{line})"] = 1000 * cumulative / n
    top = dict(sorted(functions.items(), key=lambda kv: -kv[1])[:10])
    return {
        "size": size,
        "frame": list(rgb.shape[:2]),
        "samples": n,
        "getitem_ms": statistics.median(getitem),
        "functions_ms": top,
        "files_ms": {k: statistics.median(v) for k, v in files.items()},
    }


# -----------------------------------------------------------------------------
# 6. Ratios and targets


def lookup(results: dict, path: list[str]) -> float:
    node = results
    for key in path:
        node = node[key]
    return float(node)


def ratio(results: dict, num: list[str], den: list[str], op: str, threshold: float, label: str):
    """A ratio whose parts are fields of ``results`` (their paths are recorded with it)."""
    a, b = lookup(results, num), lookup(results, den)
    value = a / b
    passed = value <= threshold if op == "<=" else value >= threshold
    return {
        "label": label,
        "value": value,
        "numerator": a,
        "denominator": b,
        "numerator_path": num,
        "denominator_path": den,
        "target": f"{op} {threshold:g}",
        "pass": bool(passed),
    }


def compute_ratios(results: dict, args) -> dict:
    ratios = {}
    for size, by_batch in results["inference"].items():
        for batch in by_batch:
            base = ["inference", size, batch]
            r = ratio(
                results,
                [*base, "vergnet", "median"],
                [*base, "grconvnet", "median"],
                "<=",
                LATENCY_TARGET,
                f"VERGNet grasp path / GR-ConvNet latency, {size} px, batch {batch} (same run)",
            )
            runs_v = by_batch[batch]["vergnet"]["runs"]
            runs_g = by_batch[batch]["grconvnet"]["runs"]
            # Same round, same background load: the quotient per round is the least noisy view.
            r["paired_median"] = statistics.median(v / g for v, g in zip(runs_v, runs_g))
            ratios[f"latency_{size}_b{batch}"] = r
    for scale, entry in results["train"].items():
        ratios[f"decode_vs_train_{scale}"] = ratio(
            results,
            ["decode_metric", scale, "ms_per_image", "median"],
            ["train", scale, "models", "vergnet+bfe", "ms_per_image", "median"],
            "<=",
            DECODE_TARGET,
            f"decode + metric / VERGNet+B_FE training step, per image, {entry['size']} px, "
            f"width {entry['width']:g}",
        )
    most = str(max(args.workers))
    for scale, entry in results["train"].items():
        size = str(entry["size"])
        if size not in results["data_loading"] or max(args.workers) == 0:
            continue
        ratios[f"loader_vs_train_{scale}"] = ratio(
            results,
            ["data_loading", size, most, "images_per_s", "median"],
            ["train", scale, "models", "vergnet+bfe", "images_per_s"],
            ">=",
            LOADER_TARGET,
            f"loader ({most} workers) / VERGNet+B_FE training images/s, {size} px, "
            f"width {entry['width']:g}",
        )
    return ratios


# -----------------------------------------------------------------------------
# Printing


def table(title: str, headers: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    line = lambda cells: "  ".join(  # noqa: E731
        c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths))
    )
    out = [f"\n{title}", line(headers), line(["-" * w for w in widths])]
    return "\n".join(out + [line(r) for r in rows])


def fmt(stats: dict, digits: int = 2) -> str:
    return f"{stats['median']:.{digits}f} ({stats['iqr']:.{digits}f})"


def report(results: dict) -> str:
    m, s = results["machine"], results["settings"]
    what = f"GPU figures: {m['gpu']}" if m["device"] == "cuda" else "CPU figures"
    lines = [
        "=" * 78,
        f"VERGNet benchmark  ({what}; all numbers from this one run)",
        f"device   {m['device']}" + (f"  {m['gpu']}  CUDA {m['cuda']}" if "gpu" in m else ""),
        f"cpu      {m['cpu']}  ({m['cores']} cores available, {m['logical_cpus']} logical)",
        f"threads  torch.set_num_threads({m['torch_threads']})",
        f"software torch {m['torch']}, python {m['python']}, {m['platform']}",
        f"date     {m['date']}  commit {m['git_commit']}  load avg {m['loadavg_start']}",
        f"settings width {s['width']:g}, sizes {s['sizes']}, repeats {s['repeats']} "
        f"(train {s['train_repeats']}), warm-up {s['warmup']}{', QUICK' if s['quick'] else ''}",
        "times: median (IQR) over interleaved repeats",
    ]
    if m.get("busy"):
        lines.append(f"WARNING  {m['busy']}")
    lines.append("=" * 78)
    for size, rows in results["complexity"].items():
        lines.append(
            table(
                f"Complexity at {size} x {size} (per image; MACs = FLOPs / 2)",
                ["model", "parameters", "GMACs"],
                [[v, f"{r['parameters']:,}", f"{r['gmacs']:.3f}"] for v, r in rows.items()],
            )
        )
    for size, by_batch in results["inference"].items():
        batches = list(by_batch)
        rows = [[v] + [fmt(by_batch[b][v]) for b in batches] for v in by_batch[batches[0]]]
        lines.append(
            table(
                f"Inference latency, ms per image, {size} px, eval + inference_mode "
                "(vergnet = grasp path, vergnet+enh = with the enhancement head)",
                ["model"] + [f"batch {b}" for b in batches],
                rows,
            )
        )
    for scale, entry in results["train"].items():
        rows = [
            [v, fmt(r["ms_per_image"], 1), f"{r['images_per_s']:.2f}"]
            for v, r in entry["models"].items()
        ]
        if scale in results["decode_metric"]:  # timed in the same interleave
            d = results["decode_metric"][scale]["ms_per_image"]
            rows.append([DECODE, fmt(d, 3), f"{1000 / d['median']:.0f}"])
        lines.append(
            table(
                f"Training step ({scale}): {entry['size']} px, width {entry['width']:g}, "
                f"batch {entry['batch']}, forward + loss + backward + Adam",
                ["model", "ms/image", "images/s"],
                rows,
            )
        )
    rows = []
    for size, by_workers in results["data_loading"].items():
        for w, r in by_workers.items():
            rows.append([f"{size} px", w, fmt(r["images_per_s"], 1)])
    lines.append(
        table(
            "Data loading: synthetic train loader (augmentation, g = 1.5), CPU",
            ["input", "workers", "images/s"],
            rows,
        )
    )
    st = results["data_profile"]
    rows = [["dataset[i] (train), plain timing", f"{st['getitem_ms']:.2f}"]]
    rows += [[f"  cProfile cumulative: {k}", f"{v:.2f}"] for k, v in st["functions_ms"].items()]
    rows += [[f"  uncached / full frame: {k}", f"{v:.2f}"] for k, v in st["files_ms"].items()]
    lines.append(
        table(
            f"Where a training sample's time goes ({st['frame'][0]}x{st['frame'][1]} frame -> "
            f"{st['size']} px, 1 thread, {st['samples']} samples)",
            ["stage", "ms/sample"],
            rows,
        )
    )
    lines.append("\n" + "=" * 78)
    for key, r in results["ratios"].items():
        if key.startswith("latency_"):
            lines.append(
                f">>> {r['label']}: {r['value']:.3f}x  (target <= {LATENCY_TARGET}x, same run; "
                f"paired per round {r['paired_median']:.3f}x)"
            )
    lines.append("=" * 78)
    lines.append(
        table(
            "Targets",
            ["target", "measured", "wanted", "result"],
            [
                [r["label"], f"{r['value']:.3f}", r["target"], "PASS" if r["pass"] else "FAIL"]
                for r in results["ratios"].values()
            ],
        )
    )
    return "\n".join(lines)


# -----------------------------------------------------------------------------
# Main


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--quick", action="store_true", help="tiny sizes, for tests (< 60 s)")
    p.add_argument("--out", type=Path, default=None, help="JSON file (default bench/results/...)")
    p.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"))
    p.add_argument(
        "--sizes",
        type=int,
        nargs="+",
        default=None,
        help="input sizes (px); the first is also the training / decoding size (default 224)",
    )
    p.add_argument("--batches", type=int, nargs="+", default=[1, 8], help="inference batches")
    p.add_argument("--width", type=float, default=None, help="channel multiplier (default 1.0)")
    p.add_argument("--repeats", type=int, default=None, help="timed rounds (inference)")
    p.add_argument("--warmup", type=int, default=None, help="untimed rounds first")
    p.add_argument("--train-repeats", type=int, default=None, help="timed training rounds")
    p.add_argument(
        "--train-size",
        type=int,
        default=None,
        help="second training scale, input px (default 112; 0 = off)",
    )
    p.add_argument("--train-width", type=float, default=0.5, help="second scale's width")
    p.add_argument("--batch", type=int, default=8, help="training / decoding / loader batch")
    p.add_argument("--gt-per-image", type=int, default=10, help="ground-truth rectangles")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: all cores)")
    p.add_argument("--data-root", type=Path, default=REPO / "data" / "synthetic")
    p.add_argument("--num-images", type=int, default=None, help="synthetic images (default 64)")
    p.add_argument(
        "--load-sizes",
        type=int,
        nargs="+",
        default=None,
        help="loader input sizes (default: sizes[0] and --train-size)",
    )
    p.add_argument("--workers", type=int, nargs="+", default=[0, 2], help="loader workers")
    p.add_argument("--load-batches", type=int, default=None, help="batches per loader run")
    p.add_argument("--load-repeats", type=int, default=None, help="timed loader rounds")
    p.add_argument("--profile-samples", type=int, default=None, help="samples to profile")
    args = p.parse_args(argv)

    # Defaults: full (the papers' sizes) or quick (tiny, for the test suite).
    quick = args.quick
    defaults = {
        "sizes": [64] if quick else [224],
        "width": 0.25 if quick else 1.0,
        "repeats": 2 if quick else 10,
        "warmup": 1 if quick else 2,
        "train_repeats": 2 if quick else 3,
        "train_size": 0 if quick else 112,
        "num_images": 16 if quick else 64,
        "load_batches": 2 if quick else 8,
        "load_repeats": 2 if quick else 3,
        "profile_samples": 2 if quick else 8,
        # quick: 1 thread, so that a busy machine's descheduled OpenMP threads cannot stall it
        "threads": 1 if quick else available_cores(),
    }
    for key, value in defaults.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    args.image_size = [120, 160] if quick else None  # quick: small frames generate in seconds
    args.crop_size = 100 if quick else 224
    if args.load_sizes is None:
        args.load_sizes = sorted({args.sizes[0], args.train_size} - {0}, reverse=True)
    for name in ("sizes", "load_sizes"):
        bad = [s for s in getattr(args, name) if s < 16 or s % 4]
        if bad:
            raise ValueError(
                f"--{name.replace('_', '-')}: sizes must be multiples of 4, >= 16: {bad}"
            )
    if args.train_size and (args.train_size < 16 or args.train_size % 4):
        raise ValueError(f"--train-size must be a multiple of 4 and >= 16, got {args.train_size}")
    if min(args.sizes) < 64:
        raise ValueError(f"--sizes: AlexNet needs inputs of at least 63 px, got {args.sizes}")
    if args.repeats < 1 or args.train_repeats < 1 or args.load_repeats < 1:
        raise ValueError("--repeats, --train-repeats and --load-repeats must be >= 1")
    return args


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda: no CUDA device is available (torch.cuda.is_available())")
    return torch.device(name)


def run_sections(args, device: torch.device, results: dict, progress) -> None:
    """Fill ``results`` section by section (so a failure keeps what was measured)."""
    progress("complexity")
    results["complexity"] = complexity_section(args.sizes, args.width, device)
    progress("inference")
    results["inference"] = inference_section(
        args.sizes, args.batches, args.width, device, args.warmup, args.repeats
    )
    scales = {"main": (args.sizes[0], args.width)}
    if args.train_size:
        scales["cpu_default"] = (args.train_size, args.train_width)
    results["train"] = {}
    for scale, (size, width) in scales.items():
        progress(f"training + decoding ({scale}: {size} px, width {width:g})")
        results["train"][scale] = train_section(
            size, width, args.batch, device, 1, args.train_repeats, args.gt_per_image
        )
    results["decode_metric"] = {k: v.pop("decode_metric") for k, v in results["train"].items()}
    progress("data loading (first use generates the synthetic dataset)")
    results["data_loading"] = loading_section(args, args.load_sizes, args.workers)
    results["data_profile"] = profile_stages(args, args.load_sizes[0], args.profile_samples)
    results["ratios"] = compute_ratios(results, args)
    results["targets"] = [
        {"target": r["label"], "wanted": r["target"], "measured": r["value"], "pass": r["pass"]}
        for r in results["ratios"].values()
    ]


def main(argv: list[str] | None = None) -> dict:
    """Run every section, print the report, write the JSON; returns the results dict."""
    args = parse_args(argv)
    device = resolve_device(args.device)
    if device.type == "cuda":
        torch.backends.cudnn.benchmark = True  # fixed input sizes: let cuDNN pick its kernels
        if args.repeats == 10 and not args.quick:
            args.repeats, args.train_repeats = 50, 20  # the GPU is fast: more rounds, same time
    torch.set_num_threads(args.threads)
    out = args.out
    if out is None:
        stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
        name = f"{device.type}{'-quick' if args.quick else ''}-{stamp}.json"
        out = REPO / "bench" / "results" / name
    out.parent.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    results: dict = {"machine": machine_info(device)}
    results["settings"] = {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()}

    def progress(what: str) -> None:
        print(f"[{time.perf_counter() - started:6.1f} s] {what}", file=sys.stderr, flush=True)

    try:
        run_sections(args, device, results, progress)
    except BaseException as error:  # keep the sections already measured, then fail loudly
        results["error"] = f"{type(error).__name__}: {error}"
        out.write_text(json.dumps(results, indent=1) + "\n")
        print(f"benchmark failed; partial results written to {out}", file=sys.stderr)
        raise
    results["machine"]["loadavg_end"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    results["machine"]["seconds"] = time.perf_counter() - started
    print(report(results))
    out.write_text(json.dumps(results, indent=1) + "\n")
    print(f"\nwritten {out} ({results['machine']['seconds']:.0f} s)")
    return results


if __name__ == "__main__":
    main()
