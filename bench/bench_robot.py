"""The benchmark's robot section: cold start and ``detect`` latency, idle and beside a CPU load,
for the torch and the ONNX Runtime backends of ``vergnet.inference.GraspDetector``.

The checkpoint is the default training job's after one step (``bench_project.default_checkpoint``)
and its ONNX export (``vergnet.export.export_checkpoint``); the frame is a synthetic test image.

- Cold start: a fresh interpreter per run (``--cold-runs``, torch and ONNX alternating) times
  ``import vergnet.inference`` + ``GraspDetector.from_checkpoint`` (and, separately, the first
  ``detect``); the ONNX runs have ``sys.modules["torch"] = None``, so they prove that path never
  imports torch. The process's whole wall time (interpreter start included) is kept too. The
  file cache is warm after the first run: the "first" entry is the coldest.
- Latency: ms per ``detect`` (one frame, top-1), each round once idle and once with
  ``--load-procs`` busy processes running beside it (paused with SIGSTOP in the idle half, so
  both halves see the same background), for the default thread count (``vergnet.inference.threads``) and,
  for torch, "all cores" (PyTorch's own default) to show what oversubscription costs.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from bench_project import datamodule, default_checkpoint
from bench_timing import REPO, cpu_load, load_average, summarize

from vergnet.inference.threads import available_cores, default_threads

COLD_SCRIPT = """
import json, sys, time
start = time.perf_counter()
if {no_torch}:
    sys.modules["torch"] = None  # any import of torch fails: this path must not need it
from vergnet.inference import GraspDetector
imported = time.perf_counter()
detector = GraspDetector.from_checkpoint({path!r}, device="cpu")
loaded = time.perf_counter()
import numpy as np
detector.detect(np.zeros((240, 320, 3), np.uint8), np.full((240, 320), 0.7, np.float32))
first = time.perf_counter()
print(json.dumps({{"import_s": imported - start, "load_s": loaded - imported,
                   "import_load_s": loaded - start, "first_detect_s": first - loaded,
                   "modules": len(sys.modules), "torch_imported": "torch" in sys.modules
                   and sys.modules["torch"] is not None}}))
"""


def cold_start(paths: dict[str, Path], runs: int) -> dict:
    """{backend: {"import_load_s", "import_s", "load_s", "first_detect_s", "process_s": stats,
    "first": the first run's import_load_s, "torch_imported": bool}} over ``runs`` fresh
    interpreters per backend, alternating."""
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}  # this checkout's sources
    raw: dict = {name: [] for name in paths}
    for _ in range(runs):
        for name, path in paths.items():
            script = COLD_SCRIPT.format(no_torch=name == "onnx", path=str(path))
            start = time.perf_counter()
            done = subprocess.run(
                [sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=300
            )
            wall = time.perf_counter() - start
            if done.returncode:
                raise RuntimeError(f"cold start ({name}) failed:\n{done.stderr[-2000:]}")
            row = json.loads(done.stdout.strip().splitlines()[-1])
            raw[name].append({**row, "process_s": wall})
    out = {}
    for name, rows in raw.items():
        keys = ("import_load_s", "import_s", "load_s", "first_detect_s", "process_s")
        out[name] = {k: summarize([r[k] for r in rows]) for k in keys}
        out[name]["first"] = rows[0]["import_load_s"]
        out[name]["torch_imported"] = any(r["torch_imported"] for r in rows)
        out[name]["modules"] = rows[0]["modules"]
    return out


def robot_frame(args, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The first synthetic test image: uint8 RGB (as a camera gives it) and depth in metres."""
    from vergnet.data.cornell import load_cornell

    dm = datamodule(args, size, 0)
    sample = load_cornell(dm.dataset("test").records[0])
    return np.rint(sample.rgb * 255).astype(np.uint8), sample.depth


def detect_latency(detectors: dict, frame, warmup: int, repeats: int, load) -> dict:
    """{"idle" | "loaded": {variant: ms per detect call stats}}: each round runs every detector
    once with the busy processes paused and once with them running (which first alternates),
    so both states see the same background; the order of the detectors rotates by round."""
    rgb, depth = frame
    names = list(detectors)
    load.off()
    for _ in range(warmup):
        for name in names:
            detectors[name].detect(rgb, depth)
    states = ("idle", "loaded")
    times: dict = {state: {name: [] for name in names} for state in states}
    cpu: dict = {state: {name: [] for name in names} for state in states}
    for r in range(repeats):
        for state in states if r % 2 == 0 else states[::-1]:
            load.on() if state == "loaded" else load.off()
            k = r % len(names)
            for name in names[k:] + names[:k]:
                start, start_cpu = time.perf_counter(), time.process_time()
                detectors[name].detect(rgb, depth)
                times[state][name].append(1000 * (time.perf_counter() - start))
                cpu[state][name].append(1000 * (time.process_time() - start_cpu))
    load.off()
    out = {state: {n: summarize(ts) for n, ts in by.items()} for state, by in times.items()}
    # CPU time of the whole process per call (all its threads): unchanged under load means the
    # extra wall time is waiting for a core, not extra work.
    out["cpu"] = {state: {n: summarize(ts) for n, ts in by.items()} for state, by in cpu.items()}
    out["paired"] = {  # loaded / idle of the same round: the least noisy view
        n: statistics.median(a / b for a, b in zip(times["loaded"][n], times["idle"][n]))
        for n in names
    }
    return out


def robot_section(args, device: torch.device, progress) -> dict:
    """Cold start and detect latency (idle, then beside ``args.load_procs`` busy processes)."""
    from vergnet.export import export_checkpoint
    from vergnet.inference import GraspDetector

    threads_before = torch.get_num_threads()
    with tempfile.TemporaryDirectory(prefix="vergnet-bench-") as tmp:
        progress("robot: training the default job's checkpoint for one step")
        ckpt = default_checkpoint(args, Path(tmp) / "run")
        onnx_path = Path(export_checkpoint(ckpt, "onnx", verify=False)["path"])
        file_mb = {"ckpt": ckpt.stat().st_size / 1e6, "onnx": onnx_path.stat().st_size / 1e6}
        progress(f"robot: cold start, {args.cold_runs} fresh interpreters per backend")
        cold = cold_start({"torch": ckpt, "onnx": onnx_path}, args.cold_runs)
        cores, default = available_cores(), default_threads()
        detectors = {
            "torch": GraspDetector.from_checkpoint(ckpt, device=str(device)),
            "onnx": GraspDetector.from_checkpoint(onnx_path, backend="onnx"),
        }
        if cores > default:
            detectors[f"torch-{cores}t"] = GraspDetector.from_checkpoint(
                ckpt, device=str(device), num_threads=cores
            )
        settings = detectors["torch"].settings()
        frame = robot_frame(args, settings["input_size"])
        progress(f"robot: detect latency, idle and beside {args.load_procs} busy processes")
        load_before = load_average()
        with cpu_load(args.load_procs) as load:
            latency = detect_latency(detectors, frame, args.warmup, args.robot_repeats, load)
            load_during = load_average()
    torch.set_num_threads(threads_before)  # the detectors set their own counts
    return {
        "checkpoint": {
            "model": settings["model"],
            "input_size": settings["input_size"],
            "crop_size": settings["crop_size"],
            "file_mb": file_mb,
        },
        "frame": list(frame[1].shape),
        "threads": {name: d.num_threads for name, d in detectors.items()},
        "default_threads": default,
        "cores": cores,
        "cold_start": cold,
        "latency_idle": latency["idle"],
        "latency_loaded": latency["loaded"],
        "latency_paired_ratio": latency["paired"],
        "cpu_ms_idle": latency["cpu"]["idle"],
        "cpu_ms_loaded": latency["cpu"]["loaded"],
        "load": {
            "busy_processes": args.load_procs,
            "loadavg_before": load_before,
            "loadavg_end": load_during,
        },
    }
