"""Timing for the benchmark: interleaved runs, their statistics, the machine, a CPU load.

``interleaved`` runs every configuration once per round, in an order rotated by one each round,
so that a burst of background load hits them all alike; ``summarize`` gives the median and the
inter-quartile range. ``cpu_load(n)`` starts n busy processes that can be paused and resumed, so
that "idle" and "under load" rounds alternate too (and stops them, by their pids, at the end).
"""

from __future__ import annotations

import datetime
import os
import platform
import signal
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import torch

from vergnet.inference.threads import available_cores

REPO = Path(__file__).resolve().parents[1]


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


class CpuLoad:
    """Busy processes beside the benchmark that can be paused and resumed: ``on()`` lets them
    run (SIGCONT), ``off()`` stops them (SIGSTOP), so loaded and idle rounds can alternate.
    Each call returns once every process has changed state (``waitpid``)."""

    def __init__(self, procs: list[subprocess.Popen]):
        self.procs = procs
        self.pids = [p.pid for p in procs]
        self.running = True

    def on(self) -> None:
        if not self.running:
            for pid in self.pids:
                os.kill(pid, signal.SIGCONT)
            for pid in self.pids:
                os.waitpid(pid, os.WCONTINUED)
            self.running = True

    def off(self) -> None:
        if self.running:
            for pid in self.pids:
                os.kill(pid, signal.SIGSTOP)
            for pid in self.pids:
                os.waitpid(pid, os.WUNTRACED)
            self.running = False


@contextmanager
def cpu_load(processes: int) -> Iterator[CpuLoad]:
    """``processes`` busy Python processes (a spinning loop each), running, while the block runs;
    stops exactly those processes (by their pids) afterwards."""
    procs = [
        subprocess.Popen([sys.executable, "-c", "while True:\n    pass"]) for _ in range(processes)
    ]
    try:
        time.sleep(1.0)  # started and spinning
        yield CpuLoad(procs)
    finally:
        for p in procs:
            p.kill()  # SIGKILL also ends a stopped process
        for p in procs:
            p.wait(timeout=10)


def load_average() -> list[float] | None:
    return list(os.getloadavg()) if hasattr(os, "getloadavg") else None


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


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
        "loadavg_start": load_average(),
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
