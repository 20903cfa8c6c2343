"""The benchmark's model and data sections: complexity, inference latency, training step with
decoding + metric, data loading and where a training sample's time goes.

Every network comes from its ``conf/model`` config and every training step is the real
``GraspModule.training_step`` (``bench_project``), timed with ``bench_timing.interleaved``.
"""

from __future__ import annotations

import cProfile
import os
import pstats
import statistics
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

import torch
from bench_project import INFER, TRAIN, datamodule, grasp_module, network
from bench_timing import interleaved, make_sync, summarize
from torch import Tensor, nn
from torch.utils.flop_counter import FlopCounterMode

from vergnet.data.depth import inpaint_depth, read_depth, read_rgb
from vergnet.data.lowlight import apply_lowlight
from vergnet.export import GraspPath
from vergnet.models import count_parameters

DECODE = "decode+metric"  # the extra entry of each training interleave


# -----------------------------------------------------------------------------
# 1. Parameters and MACs


def count_macs(model: nn.Module, x: Tensor, rgb_dark: Tensor | None) -> int:
    """Multiply-accumulates of one forward pass (FlopCounterMode counts 2 FLOPs per MAC)."""
    with torch.no_grad(), FlopCounterMode(display=False) as counter:
        model(x, rgb_dark=rgb_dark)
    return counter.get_total_flops() // 2


def complexity_section(sizes: list[int], width: float, device: torch.device) -> dict:
    """{size: {variant: {parameters, macs, gmacs}}}, MACs per image; "vergnet" counts the grasp
    path's parameters only (``vergnet.export.GraspPath``: what ``forward(x)`` runs)."""
    nets = {v: network(o, width).to(device) for v, (o, _) in INFER.items()}
    out: dict = {}
    for size in sizes:
        rows = {}
        for variant, (_, enhance) in INFER.items():
            net = nets[variant]
            x = torch.rand(1, net.in_channels, size, size, device=device)
            rgb = torch.rand(1, 3, size, size, device=device) if enhance else None
            params = count_parameters(net) if enhance else count_parameters(GraspPath(net))
            macs = count_macs(net, x, rgb)
            rows[variant] = {"parameters": params, "macs": macs, "gmacs": macs / 1e9}
        out[str(size)] = rows
    return out


# -----------------------------------------------------------------------------
# 2. Inference latency


def inference_section(
    sizes: list[int], batches: list[int], width: float, device, warmup: int, repeats: int
) -> dict:
    """{size: {batch: {variant: ms/image stats}}}; the variants of one (size, batch) interleave."""
    sync = make_sync(device)
    torch.manual_seed(0)
    nets = {v: network(o, width).to(device) for v, (o, _) in INFER.items()}
    out: dict = {}
    for size in sizes:
        out[str(size)] = {}
        for batch in batches:
            x4 = torch.rand(batch, 4, size, size, device=device)
            rgb = 0.3 * torch.rand(batch, 3, size, size, device=device)
            fns = {}
            for variant, (_, enhance) in INFER.items():
                net = nets[variant]
                x = x4[:, : net.in_channels].contiguous()
                dark = rgb if enhance else None

                def run(net=net, x=x, dark=dark):
                    with torch.inference_mode():
                        net(x, rgb_dark=dark)

                fns[variant] = run
            times = interleaved(fns, warmup, repeats, sync)
            out[str(size)][str(batch)] = {
                v: summarize([1000 * t / batch for t in ts]) for v, ts in times.items()
            }
    return out


# -----------------------------------------------------------------------------
# 3. Training step (+ 4. decoding and metric, timed in the same interleave)


def to_device(batch: dict, device) -> dict:
    """A collated batch on ``device`` (tensors, dicts and lists of tensors)."""

    def move(v):
        if isinstance(v, Tensor):
            return v.to(device)
        if isinstance(v, dict):
            return {k: move(x) for k, x in v.items()}
        if isinstance(v, list):
            return [move(x) for x in v]
        return v

    return move(batch)


def train_step_fn(module, batch: dict) -> Callable[[], Tensor]:
    """One optimisation step as Lightning's automatic optimisation takes it: the module's own
    ``training_step`` (forward, its losses, the finite check), backward, its optimiser's step.
    Lightning's loop overhead (hooks, logging, callbacks) is not included."""
    optimizer = module.configure_optimizers()
    module.train()

    def step() -> Tensor:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*self.log.*")  # no Trainer attached
            loss = module.training_step(batch, 0)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        return loss.detach()

    return step


def predicted_maps(batch: dict, noise: float = 0.1) -> dict[str, Tensor]:
    """Plausible network output: the target maps with Gaussian noise (a trained net's maps)."""
    gen = torch.Generator().manual_seed(1)
    out = {}
    for key, target in batch["maps"].items():
        n = torch.randn(target.shape, generator=gen).to(target.device)
        out[key] = target * (0.8 if key == "quality" else 1.0) + noise * n
    return out


def decode_metric_fn(module, batch: dict, inner: int) -> Callable[[], None]:
    """``inner`` rounds of what a validation step does after the forward pass: the module's
    ``decode`` and the update of its accuracy and threshold-grid metrics."""
    maps = predicted_maps(batch)
    size = tuple(batch["x"].shape[-2:])

    def run() -> None:
        for _ in range(inner):
            preds, _ = module.decode(maps, size)
            module.val_acc.update(preds, batch["grasps"])
            module.val_grid.update(preds, batch["grasps"])

    return run


def train_section(
    args, size: int, width: float, device, warmup: int, repeats: int, decode_inner: int = 5
) -> dict:
    """Training step of every variant at one scale and decode + metric, all in one interleave,
    on the first batch of the synthetic train loader; times per image."""
    sync = make_sync(device)
    torch.manual_seed(0)
    batch = to_device(next(iter(datamodule(args, size, 0).train_dataloader())), device)
    n = batch["x"].shape[0]
    fns: dict[str, Callable[[], object]] = {}
    modules = {}
    for variant, overrides in TRAIN.items():
        modules[variant] = grasp_module(overrides, width, args, size).to(device)
        fns[variant] = train_step_fn(modules[variant], batch)
    fns[DECODE] = decode_metric_fn(modules["vergnet"], batch, decode_inner)
    times = interleaved(fns, warmup, repeats, sync)
    models = {}
    for variant in TRAIN:
        stats = summarize([1000 * t / n for t in times[variant]])
        models[variant] = {"ms_per_image": stats, "images_per_s": 1000 / stats["median"]}
    decode = summarize([1000 * t / (n * decode_inner) for t in times[DECODE]])
    acc = float(modules["vergnet"].val_acc.compute())
    return {
        "size": size,
        "width": width,
        "batch": n,
        "models": models,
        "decode_metric": {
            "size": size,
            "batch": n,
            "gt_per_image": statistics.mean(len(g) for g in batch["grasps"]),
            "ms_per_image": decode,
            "accuracy": acc,  # sanity: noisy copies of the truth mostly hit
        },
    }


# -----------------------------------------------------------------------------
# 5. Data loading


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
            loader = datamodule(args, size, w).train_dataloader()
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
    (nested, so they overlap). "files" decodes the files from disk and darkens a full float
    frame, i.e. what ``__getitem__`` would pay without a cache and without window darkening.
    """
    ds = datamodule(args, size, 0).dataset("train")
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
            timed("darken full frame (float32)", apply_lowlight, ds.view.lowlight, rgb, 0)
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
