"""Side-by-side benchmark of VERGNet and its baselines, and of the robot path, in ONE run on ONE
machine.

    python bench/benchmark.py [--quick] [--out bench/results/<name>.json] [--device auto|cpu|cuda]
                              [--sizes 224] [--repeats N] [--train-size 112 --train-width 0.5]

Sections (each printed as a table and written to the JSON file):

1. complexity: parameters and multiply-accumulates (MACs = FLOPs / 2, counted by
   ``torch.utils.flop_counter.FlopCounterMode``) per image at every ``--sizes``; VERGNet both as
   its grasp path and with the enhancement head.
2. inference: latency per image, eval mode, ``torch.inference_mode``, batch 1 and 8, for every
   network of ``conf/model`` (VERGNet as its grasp path and with the enhancement head).
3. training step: ``GraspModule.training_step`` (forward, the module's losses) + backward + the
   optimiser's step on the synthetic train loader's first batch, per image; VERGNet with B_FE and
   without. At the main scale (``--sizes[0]``, ``--width``) and at the CPU-default scale.
4. decoding + metric: what a validation step adds after the forward pass (``module.decode`` and
   the accuracy and threshold-grid updates), timed inside the training interleave.
5. data loading: images/s of the synthetic DataModule's train loader for each input size and
   number of workers, plus a per-stage profile of one sample, all on CPU.
6. robot: cold start (import + ``GraspDetector.from_checkpoint`` in fresh interpreters) and
   ``detect`` latency idle and beside ``--load-procs`` busy processes, torch and ONNX backends,
   for the default training job's checkpoint (``bench_robot``).
7. targets: each target, its measured value, PASS / FAIL.

Networks, modules, data and the checkpoint come from the project itself (``bench_project``:
Hydra-composed ``conf/``, ``vergnet.checkpoint.build_network``, ``vergnet.training``). Every timing
interleaves the configurations run by run after warm-up (``bench_timing``). See bench/README.md.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/ is not a package

from bench_project import INFER, TRAIN  # noqa: E402
from bench_report import compute_limits, compute_ratios, lookup, report  # noqa: E402
from bench_robot import robot_section  # noqa: E402
from bench_sections import (  # noqa: E402
    complexity_section,
    count_macs,
    inference_section,
    loading_section,
    profile_stages,
    train_section,
)
from bench_timing import REPO, interleaved, load_average, machine_info, summarize  # noqa: E402

from vergnet.checkpoint import resolve_device  # noqa: E402
from vergnet.inference.threads import available_cores  # noqa: E402

SECTIONS = ("complexity", "inference", "train", "loading", "robot")
__all__ = ["INFER", "TRAIN", "count_macs", "interleaved", "lookup", "main", "parse_args"]
__all__ += ["resolve_device", "summarize"]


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
    p.add_argument(
        "--sections",
        nargs="+",
        choices=SECTIONS,
        default=list(SECTIONS),
        help="sections to run (targets whose parts were not measured are left out)",
    )
    p.add_argument("--no-robot", dest="robot", action="store_false", help="skip the robot section")
    p.add_argument("--cold-runs", type=int, default=None, help="fresh interpreters per backend")
    p.add_argument("--robot-repeats", type=int, default=None, help="timed detect rounds")
    p.add_argument("--load-procs", type=int, default=2, help="busy processes for 'under load'")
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
        "cold_runs": 2 if quick else 5,
        "robot_repeats": 5 if quick else 20,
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
    counts = ("repeats", "train_repeats", "load_repeats", "cold_runs", "robot_repeats")
    if min(getattr(args, k) for k in counts) < 1:
        raise ValueError("--repeats, --train-repeats, --load-repeats, --cold-runs and "
                         "--robot-repeats must be >= 1")  # fmt: skip
    return args


def run_sections(args, device: torch.device, results: dict, progress) -> None:
    """Fill ``results`` section by section (so a failure keeps what was measured)."""
    chosen = set(args.sections) - (set() if args.robot else {"robot"})
    if "complexity" in chosen:
        progress("complexity")
        results["complexity"] = complexity_section(args.sizes, args.width, device)
    if "inference" in chosen:
        progress("inference")
        results["inference"] = inference_section(
            args.sizes, args.batches, args.width, device, args.warmup, args.repeats
        )
    if "train" in chosen:
        scales = {"main": (args.sizes[0], args.width)}
        if args.train_size:
            scales["cpu_default"] = (args.train_size, args.train_width)
        results["train"] = {}
        for scale, (size, width) in scales.items():
            progress(f"training + decoding ({scale}: {size} px, width {width:g})")
            results["train"][scale] = train_section(
                args, size, width, device, 1, args.train_repeats
            )
        results["decode_metric"] = {k: v.pop("decode_metric") for k, v in results["train"].items()}
    if "loading" in chosen:
        progress("data loading (first use generates the synthetic dataset)")
        results["data_loading"] = loading_section(args, args.load_sizes, args.workers)
        results["data_profile"] = profile_stages(args, args.load_sizes[0], args.profile_samples)
    if "robot" in chosen:
        results["robot"] = robot_section(args, device, progress)
    results["ratios"] = compute_ratios(results, args)
    results["limits"] = compute_limits(results)
    results["targets"] = [
        {"target": r["label"], "wanted": r["target"], "measured": r["value"], "pass": r["pass"]}
        for r in [*results["ratios"].values(), *results["limits"].values()]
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
    results["machine"]["loadavg_end"] = load_average()
    results["machine"]["seconds"] = time.perf_counter() - started
    print(report(results))
    out.write_text(json.dumps(results, indent=1) + "\n")
    print(f"\nwritten {out} ({results['machine']['seconds']:.0f} s)")
    return results


if __name__ == "__main__":
    main()
